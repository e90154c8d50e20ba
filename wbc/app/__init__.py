"""The application: the `wbc` command's commands and what they draw, serve and measure.

cli (the command line), compare, variants, plants, soak, sweep (studies of one scenario),
bench (the cost of a control step, beside its peers; peers/ are its workers, run in their own
environments and importing nothing of wbc), rig (a rig file proposed for a URDF), plots
(figures), scene, view, server and export (the browser view, live and recorded), progress.

May import: wbc.base, wbc.core and wbc.lab.
"""
