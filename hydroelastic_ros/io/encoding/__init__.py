"""Message encoding: the output table, message definitions, CDR encoders, topics."""
