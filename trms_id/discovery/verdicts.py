"""The verdicts of ``trms-id discover``: one vocabulary for the report headline, ``discovery.json`` and the exit code.

Every place that states the outcome of a discovery run reads it from here, so the headline of
``report.md``, the ``verdict`` field of ``discovery.json``, what ``trms-id discover`` prints and its exit
code cannot disagree.

=================  =====  ======================================================================================
verdict            exit   meaning
=================  =====  ======================================================================================
``found``          0      at least one library effect passed every acceptance rule; the final model contains it
``ambiguous``      0      confusable effects pass equally well; nothing is picked, the separating experiment is
                          named
``nothing_missing`` 0     the residual tests of the (best) nominal model pass and no library effect passes the
                          acceptance rules: nothing is detected
``unexplained``    0      the residuals are not white, yet no library effect passes the acceptance rules:
                          something the library cannot name may be missing (or the noise is coloured)
``no_candidates``  0      the residuals are not white, but no library effect applies to this model
``nominal_failed`` 1      the nominal fit did not converge, has non-finite residuals or follows the integration
                          step at every step tried: no effect is blamed
``failed``         1      a step the verdict depends on failed for every candidate (every refit raised or did
                          not converge): no conclusion
=================  =====  ======================================================================================

Exit code 2 stays what it is for every command: bad configuration or data (nothing was run).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Sequence


@dataclass(frozen=True)
class Verdict:
    """One verdict: its code, what it means, the CLI exit code, and whether it names an effect."""

    code: str
    meaning: str
    exit_code: int
    names_effect: bool = False

    def to_dict(self) -> dict:
        return {"code": self.code, "meaning": self.meaning, "exit_code": self.exit_code}


VERDICTS: dict[str, Verdict] = {v.code: v for v in (
    Verdict("found", "at least one library effect passed every acceptance rule; the final model contains it", 0,
            True),
    Verdict("ambiguous", "confusable effects pass equally well; nothing is picked", 0, True),
    Verdict("nothing_missing", "the residual tests of the nominal model pass and no library effect passes the "
                               "acceptance rules: no missing effect is detected", 0),
    Verdict("unexplained", "the residuals are not white, yet no library effect passes the acceptance rules", 0),
    Verdict("no_candidates", "the residuals are not white, but no library effect applies to this model", 0),
    Verdict("nominal_failed", "the nominal fit did not converge, has non-finite residuals or follows the integration "
            "step at every step tried; no effect is blamed", 1),
    Verdict("failed", "every candidate refit failed numerically; no conclusion", 1),
)}


def verdict(code: str) -> Verdict:
    """The :class:`Verdict` of ``code`` (KeyError naming the vocabulary for anything else)."""
    try:
        return VERDICTS[code]
    except KeyError:
        raise KeyError(f"unknown discovery verdict {code!r} (verdicts: {', '.join(VERDICTS)})") from None


def accepted_labels(names: Sequence[str], shapes: Sequence[Mapping[str, Any]]) -> tuple[str, ...]:
    """The accepted effects as the headline names them: each by its name, with its grid point where the same
    effect was accepted at two (a Coulomb friction added again at a narrower smoothing width in a later
    iteration, because the shape lies between grid points), so the headline never reads "found: coulomb@w2,
    coulomb@w2" (a two-mass drive probe, stop 26)."""
    def shape_text(shape: Mapping[str, Any]) -> str:
        return ", ".join(f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}" for k, v in shape.items())

    names = list(names)
    return tuple(f"{n} ({shape_text(s)})" if names.count(n) > 1 and s else n for n, s in zip(names, shapes))


def headline(code: str, found: Sequence[str] = (), ambiguous: Sequence[str] = (), separating: str = "",
             detail: str = "") -> str:
    """The one-sentence outcome printed by the CLI and at the top of ``report.md`` (Markdown emphasis)."""
    v = verdict(code)
    if code == "found":
        text = f"**found**: {', '.join(found)}"
    elif code == "ambiguous":
        text = f"**ambiguous** between {', '.join(ambiguous)} — separate with: {separating}"
    elif code == "nothing_missing":
        text = "**nothing missing** (the residual tests of the nominal model pass, and no candidate passes)"
    elif code == "unexplained":
        text = ("**unexplained residual structure** (the residuals are not white, but no library effect passes the "
                "acceptance rules: something the library cannot name may be missing, or the noise is coloured; "
                "nothing is reported as discovered)")
    elif code == "no_candidates":
        text = ("**no candidates** (the residuals are not white, but no library effect applies to this model; "
                "nothing could be tested)")
    elif code == "nominal_failed":
        text = "**nominal fit failed** (no effect is blamed on a nominal model that is not at an optimum)"
    else:
        text = f"**failed** ({v.meaning})"
    return text + (f" — {detail}" if detail else "")


def plain(text: str) -> str:
    """``headline`` without Markdown emphasis (for the terminal)."""
    return text.replace("**", "")
