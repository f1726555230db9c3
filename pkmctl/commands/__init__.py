"""Stage runners: load a config and its inputs, call the library, write the artefacts."""
