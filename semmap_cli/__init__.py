"""The `semmap` command line: click commands that parse, configure, call a stage and render with rich."""
