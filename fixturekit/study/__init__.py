"""One part's study: the pipeline from a part file to the ranked tables.

- :mod:`.pipeline`: :func:`~.pipeline.run_study` (the free search or a scheme, refinement, ranking,
  the fixture analysis) and :func:`~.pipeline.score_layouts`.
- :mod:`.prepare`: load, segment, sample (the stages before any fixel check).
- :mod:`.evaluate`: the evaluator the search calls (pruning, closure LP, access), and the timer.
- :mod:`.records`: :class:`~.records.LayoutRecords`, the per-layout arrays before they are tables.
- :mod:`.refining`: one refine-and-rescore step for the free search and the schemes.
- :mod:`.seeds`: warm starts.
- :mod:`.ranking`: one status per layout and every ``rank_by``.
- :mod:`.tabulate`: layouts.csv, contacts.csv, faces.csv and summary.json from the records.
- :mod:`.check`: the ``check`` command's study of a user's layouts.
- :mod:`.results`: :class:`~.results.StudyResult`.
- :mod:`.workers`: the study's per-candidate and per-layout work (access, LPs, refinements, the
  fixture analysis, the build) on several processes.

The public names are :func:`fixturekit.run_study` and friends; this package imports nothing on
its own, so a module of it can be imported without loading the others.
"""
