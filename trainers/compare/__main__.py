import sys

from trainers.compare.run import cli_main

sys.exit(cli_main())
