"""``lmorph studio``: the simulation environment, a local web application (docs/studio.md).

The server (:mod:`lmorph.studio.server`) and its worker processes (:mod:`lmorph.studio.worker`)
call lmorph only through :mod:`lmorph.studio.core`; files are confined to the root by
:mod:`lmorph.studio.files`. Importing this package imports none of the server stack.
"""
