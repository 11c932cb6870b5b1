"""The paper's claims, each check registered with its record by :func:`registry.claim`.

A claim's check reads the tables an experiment writes (``data/results/<experiment>/*.csv``,
or the same tables in memory) and returns the status it measures with the numbers behind it.
``tests/test_claims.py`` asserts that every status measured on the experiments' own runs (the
pooled runs of their two seed blocks, :func:`registry.block_statuses`) equals the recorded one, so
a change that flips a claim fails until the record (and the report) is updated with its explanation.
``python -m replicate.report`` writes the claims table of the report from the results.

Every check states its rule in its docstring; a rule changed or written after its numbers were
seen says so, with its earlier verdict, in the claim's ``revised``. The thresholds are
named constants of :mod:`replicate.paper`, each with its reason. A status is one of
:data:`STATUSES`: replicated, partly, not replicated, inconclusive (a CI straddles the rule's
threshold: the claim's ``why`` says which argument carries the verdict), untestable, or not
tested here; each claim's ``robustness`` says how far its verdict can be leaned on.

To add a claim, write its check in :mod:`replicate.claims.body`, :mod:`replicate.claims.buoy`
or :mod:`replicate.claims.comparisons` (the buoy's claims comparing two rewards, batteries or
spans of days) and decorate it with ``@claim(id, statement=..., expected=..., why=...)``; the report lists the
claims in the order they are registered (body, buoy, comparisons, each in file order).
"""

# importing body, then buoy, then comparisons registers their claims, in the report's order
from replicate.claims import body, buoy, comparisons  # noqa: F401
from replicate.claims.registry import CLAIMS, STATUSES, Claim, Measured, evaluate, load_results

__all__ = ["CLAIMS", "STATUSES", "Claim", "Measured", "evaluate", "load_results"]
