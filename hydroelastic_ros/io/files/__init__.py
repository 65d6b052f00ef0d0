"""File formats: body YAML, basis and family files, reports, parameters, manoeuvres."""
