"""The umbrella command line ``chugo``."""
