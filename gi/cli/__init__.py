"""`gi-bake`: the command line, one module per command group, flags mapped to settings in
options.py."""
