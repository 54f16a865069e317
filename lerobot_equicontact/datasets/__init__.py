"""Dataset schemas, recording and conversion helpers."""
