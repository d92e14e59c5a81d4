"""Seeing a run: ``run.mcap`` (:mod:`.mcap_log`), the local web page of ``hil view`` and
``hil run --view`` (:mod:`.server`, ``static/``), and the scene they share
(:mod:`.scene`, :mod:`.runview`). docs/view.md says how to use them."""
