"""`python -m wgpu_il.bench ARGS` = `wgpu-il bench ARGS`."""

import sys

from ..cli.bench import main

sys.exit(main())
