"""File formats: body YAML, basis files, reports, parameters, MCAP."""
