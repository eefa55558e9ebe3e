"""Template third-party tkc plugin."""
