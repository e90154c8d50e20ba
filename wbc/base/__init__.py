"""The base layer: what every other layer uses, and nothing of wbc above it.

errors (the exception hierarchy), limits (the sizes wbc accepts, and ranged settings), text
(safe printing of users' text, the did-you-mean hint), jsonio (strict JSON), files (atomic
writes), config (strict TOML reading), resources (the shipped folders), version.

Layers, lowest first: base, core, lab, app. A module imports from its own layer and the layers
below it only, never the package's ``wbc/__init__`` (tests/test_layers.py checks both, and that no
two modules import each other through any chain).
"""
