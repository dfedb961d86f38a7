"""Pure math shared by every stage: no I/O here."""
