import sys

from chuteflow.cli.main import main

sys.exit(main())
