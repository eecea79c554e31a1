import sys

from collabtask.cli import main

sys.exit(main())
