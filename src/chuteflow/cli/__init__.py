"""The command-line interface (``chuteflow`` / ``python -m chuteflow``)."""
