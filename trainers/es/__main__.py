import sys

from trainers.es.command import main

sys.exit(main())
