import sys

from turbot.cli import main

sys.exit(main())
