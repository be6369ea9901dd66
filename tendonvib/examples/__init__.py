"""Examples that run: each is one function with keyword options (``python -m tendonvib.examples.NAME``)."""
