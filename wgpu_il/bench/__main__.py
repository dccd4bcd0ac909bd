"""`python -m wgpu_il.bench ARGS` = `wgpu-il bench ARGS`."""

import sys

from .run import main

sys.exit(main())
