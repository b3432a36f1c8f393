import sys

from flexflight.cli import main

sys.exit(main())
