"""The rerun viewer of ``epicycle view`` (issue #16).

:mod:`.updates` holds the viewer-neutral updates and the bounded, drop-counting queue;
:mod:`.content` turns an analysed recording into updates; :mod:`.rerun_sink` is the one
module that talks to rerun, in its own thread.
"""
