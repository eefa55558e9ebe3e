"""tkc_rerun: streams runs and offline evaluations to the rerun viewer (``viz=rerun``).

Needs the optional extra: ``pip install ".[viz]"`` (in the tkc repository) (PyPI ``rerun-sdk``).
"""
