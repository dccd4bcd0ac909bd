"""`python -m wgpu_il.viewer [SCENE] [OPTIONS]` = `wgpu-il view`."""

import sys

from .app import main

sys.exit(main())
