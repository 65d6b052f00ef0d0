"""Input and output: file formats, MCAP recordings, message encoding; typed errors."""
