"""The ``uavsearch`` sub-commands, one module each: its arguments, its help and what it runs.

Each module holds one :class:`~bridge.cli.commands.command.Command` (``COMMAND``), registered in
:data:`bridge.cli.main.COMMANDS`. Heavy modules are imported inside the command's function, so
``--help`` stays fast; the work itself is done by ``bridge.runners`` and ``bridge.studies``.
"""
