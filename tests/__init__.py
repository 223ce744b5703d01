"""tests/ is a package so pytest never puts tests/ itself on sys.path.

With tests/ on sys.path (what prepend import mode does for a conftest.py in a
folder without __init__.py), tests/sensors/ and tests/deathstar/ became
namespace packages `sensors` and `deathstar` that shadow the installed plugins
(the editable-install finder runs after the path finder). As a package,
tests/conftest.py is `tests.conftest` and the repository root goes on sys.path
instead, where no folder has a plugin's name (plugins live under plugins/).
"""
