"""``python -m gaze_pipeline.cli``, as the ``gaze-pipeline`` command."""

import sys

from gaze_pipeline.cli import main

sys.exit(main())
