"""The studies ``scppl reproduce`` runs, one module each, and what they share.

Bottom up (each module imports only those before it; ``tests/test_layering.py`` checks):

- :mod:`~scppl.studies.runs`: :class:`Setting` (what was asked), :class:`RunSpec` (one
  training run), :func:`build_config` and :func:`config_hash` (its config and run
  directory);
- :mod:`~scppl.studies.outputs`: what a finished run directory holds (per-seed rows,
  episodes, CTE, cost), terrain maps and recordings;
- :mod:`~scppl.studies.study`: :class:`Study`, the shape of a study (routes, seeds, plan,
  outputs), :class:`PlannedRun` and :class:`Finished`;
- :mod:`~scppl.studies.references` (the expert and blind rows) and
  :mod:`~scppl.studies.sweeps` (what the horizon and β sweeps share);
- the studies: :mod:`~scppl.studies.main`, :mod:`~scppl.studies.horizon`,
  :mod:`~scppl.studies.beta`, :mod:`~scppl.studies.ablation`, and the main study's
  variants :mod:`~scppl.studies.long_routes` and :mod:`~scppl.studies.baselines`;
- :mod:`~scppl.studies.registry`: :data:`STUDIES`, name → study.

:mod:`scppl.reproduce` runs any of them through :mod:`scppl.jobs`. This file imports
nothing, so importing one module of the package does not import them all.
"""
