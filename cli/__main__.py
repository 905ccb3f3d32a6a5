import sys

from faea.cli.main import main

sys.exit(main())
