"""`python -m wgpu_il.viewer [SCENE] [OPTIONS]` = `wgpu-il view`."""

import sys

from ..cli.view import main

sys.exit(main())
