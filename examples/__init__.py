"""Examples of control designs on the public model (docs/model-api.md); run from the repository root."""
