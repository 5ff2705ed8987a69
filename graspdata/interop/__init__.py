"""Adapters to other libraries' detection types (each imports its library lazily)."""
