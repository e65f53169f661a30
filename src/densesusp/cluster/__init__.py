"""Executors of a sweep: where and how its points run (docs/cluster.md).

- :mod:`.local`: the points on this machine's cores (``densesusp sweep --executor local``, the default), one
  process per point, a failed point isolated (its children held, the others run);
- :mod:`.slurm`: each point one SLURM batch job running ``densesusp run`` on its own directory, checkpointed and
  requeued near its time limit, a frictional point after its frictionless parent (``--executor slurm``);
- :mod:`.status`: what each point of a sweep directory is doing (``densesusp sweep DIR --status``);
- :mod:`.plan`: the projected cost of a sweep from measured figures (``densesusp sweep STUDY --plan``).

:mod:`densesusp.sweep` builds the points and the summary; it uses :mod:`.local` only, the others use it.
"""
