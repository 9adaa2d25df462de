"""The API's routes: thin, they validate and wire; services do the work."""
