"""Classical designs of experiments, one plain function per design.

Every function takes a factor space (a :class:`~doe.Factor`, a list of them or a
:class:`~doe.FactorSpace`), asks pyDOE for the design matrix in coded units
(-1 at a factor's ``low``, +1 at its ``high``) and returns the design Dataset
built by :func:`~doe.design_dataset`: dimension ``run``, one variable per factor
in natural units, the design's name in ``attrs["design"]`` and what defines it
(generators, defining relation, resolution, axial distance, centre points,
seed...) in the other global attrs.

Runs come in the order pyDOE builds them (see each function's Notes); randomise
the run order of a physical campaign yourself.

References
----------
Box, G. E. P., Hunter, J. S. and Hunter, W. G. (2005). *Statistics for
Experimenters: Design, Innovation, and Discovery*, 2nd edition. Wiley.
ISBN 978-0-471-71813-0.
"""

from __future__ import annotations

__all__ = [
    "box_behnken",
    "central_composite",
    "fractional_factorial",
    "full_factorial",
    "latin_hypercube",
    "plackett_burman",
    "sweep",
]

import math
import re
import string
from collections.abc import Iterable, Mapping, Sequence
from decimal import Decimal, localcontext

import numpy as np
import pydoe
import xarray as xr

from ._space import Factor, FactorSpace, _param_error, as_space, design_dataset

SpaceLike = FactorSpace | Sequence[Factor] | Factor

#: Letters naming factor positions in textbook generators ("E=ABC"). ``I`` is
#: skipped, as in Box, Hunter & Hunter and most software, because ``I`` is the
#: identity of the defining relation; the ninth factor is ``J``.
_POSITION_LETTERS = "ABCDEFGHJKLMNOPQRSTUVWXYZ"

_CCD_KINDS = {
    "circumscribed": "circumscribed",
    "ccc": "circumscribed",
    "inscribed": "inscribed",
    "cci": "inscribed",
    "face_centred": "face_centred",
    "face_centered": "face_centred",
    "faced": "face_centred",
    "ccf": "face_centred",
}
_PYDOE_FACE = {"circumscribed": "ccc", "inscribed": "cci", "face_centred": "ccf"}
_CCD_ALPHAS = {"rotatable": "rotatable", "r": "rotatable", "orthogonal": "orthogonal", "o": "orthogonal"}

_LHS_CRITERIA = {
    "center": "center",
    "c": "center",
    "maximin": "maximin",
    "m": "maximin",
    "centermaximin": "centermaximin",
    "cm": "centermaximin",
    "correlation": "correlation",
    "corr": "correlation",
}


# --------------------------------------------------------------------------- helpers


def _is_int(value: object) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def _check_int(value: object, name: str, where: str, minimum: int) -> int:
    if not _is_int(value) or value < minimum:
        raise _param_error(name, where, f"an int >= {minimum}", value)
    return int(value)


def _space(space: object, where: str, min_factors: int = 1) -> FactorSpace:
    """Normalise ``space`` with :func:`as_space`, with errors in the template."""
    if not isinstance(space, (FactorSpace, Factor, xr.Dataset, Iterable)) or isinstance(
        space, (str, bytes, Mapping)
    ):
        raise TypeError(
            f"The 'space' parameter of {where} must be a doe.Factor, a list of "
            f"doe.Factor or a doe.FactorSpace. Got {space!r} instead."
        )
    fs = as_space(space)
    if len(fs) < min_factors:
        raise _param_error(
            "space", where, f"a space of at least {min_factors} factors", fs.names
        )
    return fs


def _center_rows(k: int, n: int) -> np.ndarray:
    return np.zeros((n, k))


# --------------------------------------------------------------------------- sweep


def sweep(
    factor: Factor | SpaceLike,
    step: float | None = None,
    *,
    num: int | None = None,
    fixed: Mapping[str, float] | None = None,
) -> xr.Dataset:
    """One-factor sweep from ``low`` to ``high`` inclusive, equally spaced.

    Parameters
    ----------
    factor : Factor
        The swept factor (a one-factor list or space is accepted too).
    step : float, optional
        Distance between successive runs [``factor.units``]. It must divide
        ``high - low`` into a whole number of steps (within 1e-9 relative).
    num : int, optional
        Number of runs (>= 2), instead of ``step``. Give exactly one of
        ``step`` and ``num``.
    fixed : mapping of str to float, optional
        Values at which the other inputs are held during the sweep
        [their own units]. Stored as global attrs ``fixed_<name>`` only; they
        are not design variables.

    Returns
    -------
    xarray.Dataset
        The design, ``attrs["design"] == "sweep"``, with ``step`` and ``num``
        in the global attrs.

    Notes
    -----
    The values are computed in decimal arithmetic from the shortest decimal
    forms of ``low`` and ``high``, so ``Factor("restitution_pw", 0.10, 0.90)``
    with ``step=0.05`` gives exactly the floats ``0.1, 0.15, ..., 0.9`` with no
    binary drift, and the last run is exactly ``high``.

    A one-factor-at-a-time sweep estimates no interaction: use it for
    sensitivity curves of one parameter, not for screening (Box, Hunter &
    Hunter 2005, ch. 5).

    References
    ----------
    Box, G. E. P., Hunter, J. S. and Hunter, W. G. (2005). *Statistics for
    Experimenters*, 2nd edition, Wiley, ch. 5. ISBN 978-0-471-71813-0.

    Examples
    --------
    >>> from doe import Factor, sweep
    >>> ds = sweep(Factor("restitution_pw", 0.10, 0.90), step=0.05)
    >>> ds.sizes["run"]
    17
    """
    where = "doe.sweep"
    space = _space(factor, where)
    if len(space) != 1:
        raise _param_error("factor", where, "a single doe.Factor", space.names)
    f = space[0]
    span = f.high - f.low
    if (step is None) == (num is None):
        raise ValueError(
            f"Exactly one of the 'step' and 'num' parameters of {where} must be given. "
            f"Got step={step!r} and num={num!r} instead."
        )
    if step is not None:
        if (
            not isinstance(step, (int, float, np.integer, np.floating))
            or isinstance(step, (bool, np.bool_))
            or not math.isfinite(step)
            or not 0 < step <= span
        ):
            raise _param_error(
                "step", where, f"a number in (0, high - low] = (0, {span:g}] {f.units}", step
            )
        ratio = span / float(step)
        n_steps = round(ratio)
        if abs(ratio - n_steps) > 1e-9 * ratio:
            raise _param_error(
                "step",
                where,
                f"a divisor of high - low = {span:g} {f.units} of factor {f.name!r} "
                f"(it gives {ratio:.12g} steps); choose a step that divides the range or "
                "give num instead",
                step,
            )
    else:
        n_steps = _check_int(num, "num", where, 2) - 1

    with localcontext() as ctx:
        ctx.prec = 34
        lo, hi = Decimal(repr(f.low)), Decimal(repr(f.high))
        delta = (hi - lo) / n_steps
        natural = np.array([float(lo + i * delta) for i in range(n_steps + 1)])
    natural[-1] = f.high
    actual_step = float(delta)

    attrs: dict[str, object] = {"step": actual_step, "num": n_steps + 1}
    if fixed is not None:
        if not isinstance(fixed, Mapping):
            raise _param_error("fixed", where, "a mapping of input name to value", fixed)
        for key, value in fixed.items():
            if not isinstance(key, str) or not key.isidentifier():
                raise _param_error("fixed", where, "keyed by valid Python identifiers", key)
            if key in (f.name, f.label):
                raise _param_error(
                    "fixed", where, f"free of the swept factor {f.name!r}", dict(fixed)
                )
            if (
                not isinstance(value, (int, float, np.integer, np.floating))
                or isinstance(value, (bool, np.bool_))
                or not math.isfinite(value)
            ):
                raise _param_error("fixed", where, f"a finite number for {key!r}", value)
            attrs[f"fixed_{key}"] = float(value)

    coded = f.to_coded(natural)[:, None]
    return design_dataset(space, coded, "sweep", natural=natural[:, None], attrs=attrs)


# --------------------------------------------------------------------------- factorials


def full_factorial(space: SpaceLike, levels: int = 2, *, center_points: int = 0) -> xr.Dataset:
    """Full factorial design with ``levels`` equally spaced levels per factor.

    Parameters
    ----------
    space : FactorSpace or list of Factor or Factor
        The factors.
    levels : int, default 2
        Number of levels of every factor (>= 2), equally spaced from coded -1
        (``low``) to +1 (``high``). ``levels=2`` gives the :math:`2^k`
        factorial, ``levels=3`` the :math:`3^k` one (coded -1, 0, +1).
    center_points : int, default 0
        Extra runs at coded 0 (the centre of every factor), appended after the
        factorial runs; with two levels they estimate curvature and pure error.

    Returns
    -------
    xarray.Dataset
        ``levels**k + center_points`` runs; attrs ``levels`` and
        ``center_points``.

    Notes
    -----
    Two levels come from :func:`pydoe.ff2n`, whose rows are in lexicographic
    order (the *last* factor changes fastest, the reverse of Yates order);
    more levels come from :func:`pydoe.fullfact`, where the *first* factor
    changes fastest (Yates order).

    References
    ----------
    Box, G. E. P., Hunter, J. S. and Hunter, W. G. (2005). *Statistics for
    Experimenters*, 2nd edition, Wiley, ch. 5. ISBN 978-0-471-71813-0.
    """
    where = "doe.full_factorial"
    fs = _space(space, where)
    levels = _check_int(levels, "levels", where, 2)
    center_points = _check_int(center_points, "center_points", where, 0)
    k = len(fs)
    if levels == 2:
        coded = pydoe.ff2n(k)
    else:
        index = pydoe.fullfact([levels] * k)
        coded = -1.0 + 2.0 * index / (levels - 1)
    coded = np.vstack([coded, _center_rows(k, center_points)])
    return design_dataset(
        fs,
        coded,
        "full_factorial",
        attrs={"levels": levels, "center_points": center_points},
    )


def _parse_generators(generators: str | Sequence[str], k: int, where: str):
    """Parse either generator notation.

    Returns
    -------
    words : dict[int, tuple[int, frozenset[int]]]
        For each generated factor position: (sign, set of base positions).
    pydoe_gen : str
        The equivalent :func:`pydoe.fracfact` generator string.
    """
    original = generators
    if isinstance(generators, (list, tuple)) and all(isinstance(g, str) for g in generators):
        generators = " ".join(generators)
    if not isinstance(generators, str):
        raise TypeError(
            f"The 'generators' parameter of {where} must be a str such as 'E=ABC F=BCD' "
            f"or 'a b c d abc bcd'. Got {original!r} instead."
        )
    text = re.sub(r"\s*=\s*", "=", generators.strip())
    tokens = [t for t in re.split(r"[\s,]+", text) if t]
    if not tokens:
        raise _param_error("generators", where, "a non-empty generator string", original)

    words: dict[int, tuple[int, frozenset[int]]] = {}
    if any("=" in t for t in tokens):
        # Textbook form "E=ABC F=-BCD": letters are factor positions.
        if k > len(_POSITION_LETTERS):
            raise _param_error(
                "generators",
                where,
                f"in the pyDOE form ('a b ... ab') for more than {len(_POSITION_LETTERS)} factors",
                original,
            )
        letters = _POSITION_LETTERS[:k]
        pattern = re.compile(r"^([A-Za-z])=([+-]?)([A-Za-z]+)$")
        for t in tokens:
            m = pattern.match(t)
            if m is None:
                raise _param_error(
                    "generators",
                    where,
                    "either all of the form 'E=ABC' or all of the pyDOE form 'a b c abc'",
                    original,
                )
            lhs, sign, rhs = m.group(1).upper(), m.group(2), m.group(3).upper()
            for ch in lhs + rhs:
                if ch not in letters:
                    raise _param_error(
                        "generators",
                        where,
                        f"written with the letters {' '.join(letters)} of the {k} factors "
                        "(I is skipped, being the identity)",
                        original,
                    )
            if len(set(rhs)) != len(rhs):
                raise _param_error(
                    "generators", where, "words without repeated letters", t
                )
            pos = letters.index(lhs)
            if pos in words:
                raise _param_error(
                    "generators", where, f"defining factor {lhs} only once", original
                )
            words[pos] = (-1 if sign == "-" else 1, frozenset(letters.index(c) for c in rhs))
        base = [i for i in range(k) if i not in words]
        if not base:
            raise _param_error(
                "generators", where, "leaving at least one base factor undefined", original
            )
        for pos, (_, w) in words.items():
            if not w.issubset(base):
                raise _param_error(
                    "generators",
                    where,
                    "products of base factors only (factors not defined by a generator)",
                    original,
                )
        base_name = {p: string.ascii_lowercase[r] for r, p in enumerate(base)}
        terms = []
        for i in range(k):
            if i in words:
                sign, w = words[i]
                terms.append(("-" if sign < 0 else "") + "".join(base_name[p] for p in sorted(w)))
            else:
                terms.append(base_name[i])
        return words, " ".join(terms)

    # pyDOE form "a b c d abc -bcd": one term per factor, in order.
    if len(tokens) != k:
        raise _param_error(
            "generators",
            where,
            f"a string of {k} terms, one per factor (letters like 'a' for base factors and "
            "words like 'abc' for generated ones)",
            original,
        )
    pattern = re.compile(r"^([+-]?)([A-Za-z]+)$")
    parsed = []
    for t in tokens:
        m = pattern.match(t)
        if m is None:
            raise _param_error(
                "generators", where, "made of letters with an optional sign", t
            )
        parsed.append((m.group(1), m.group(2).lower()))
    base_letters = [w for s, w in parsed if len(w) == 1]
    expected = list(string.ascii_lowercase[: len(base_letters)])
    if base_letters != expected:
        raise _param_error(
            "generators",
            where,
            f"a string whose single-letter (base) terms are {' '.join(expected)} in that "
            "order",
            original,
        )
    base_pos = {}
    for i, (s, w) in enumerate(parsed):
        if len(w) == 1:
            if s == "-":
                raise _param_error(
                    "generators", where, "free of signs on base factors", tokens[i]
                )
            base_pos[w] = i
    for i, (s, w) in enumerate(parsed):
        if len(w) == 1:
            continue
        if len(set(w)) != len(w) or not set(w).issubset(base_pos):
            raise _param_error(
                "generators",
                where,
                f"words of distinct base letters {' '.join(expected)}",
                tokens[i],
            )
        words[i] = (-1 if s == "-" else 1, frozenset(base_pos[c] for c in w))
    pydoe_gen = " ".join(s.replace("+", "") + w for s, w in parsed)
    return words, pydoe_gen


def _word_str(sign: int, positions: Iterable[int]) -> str:
    return ("-" if sign < 0 else "") + "".join(_POSITION_LETTERS[p] for p in sorted(positions))


def _defining_relation(words: Mapping[int, tuple[int, frozenset[int]]]) -> list[tuple[int, frozenset[int]]]:
    """All words of the defining relation, products of the generator words.

    Each generator ``X = s W`` gives the word ``s XW`` (``I = s XW``); the
    defining relation holds the products of every non-empty subset of them,
    the product of two words being the symmetric difference of their letters.
    Order: g1, g2, g1g2, g3, g1g3, g2g3, g1g2g3, ...
    """
    gens = [(sign, w | {pos}) for pos, (sign, w) in sorted(words.items())]
    out = []
    for mask in range(1, 2 ** len(gens)):
        sign, letters = 1, frozenset()
        for j, (s, w) in enumerate(gens):
            if mask >> j & 1:
                sign *= s
                letters = letters ^ w
        out.append((sign, letters))
    return out


def fractional_factorial(
    space: SpaceLike, generators: str | Sequence[str], *, center_points: int = 0
) -> xr.Dataset:
    """Two-level fractional factorial design from its generators.

    Parameters
    ----------
    space : FactorSpace or list of Factor
        The factors; factor ``i`` is letter ``i`` of ``ABCDEFGHJK...`` (``I``
        is skipped, being the identity).
    generators : str
        Either the textbook form ``"E=ABC F=BCD"`` (letters are factor
        positions; the base factors are those no generator defines; a word may
        carry a sign, ``"E=-ABC"``), or the :func:`pydoe.fracfact` form
        ``"a b c d abc bcd"``, one term per factor in order, whose single
        letters (the base factors) must be ``a, b, c, ...`` in that order.
        Both give the same design.
    center_points : int, default 0
        Extra runs at coded 0, appended after the :math:`2^{k-p}` runs.

    Returns
    -------
    xarray.Dataset
        ``2**(k - p) + center_points`` runs. Global attrs: ``generators``
        (textbook form, ``"E=ABC F=BCD"``), ``generators_pydoe``,
        ``factor_letters`` (``"A=pps B=ppd ..."``), ``defining_relation``
        (``"I = ABCE = BCDF = ADEF"``), ``resolution`` (length of its
        shortest word) and ``center_points``.

    Raises
    ------
    ValueError
        If the generators do not define one term per factor, use unknown
        letters, or give a design of resolution below III (main effects
        aliased with each other).

    Notes
    -----
    The runs are those of :func:`pydoe.fracfact`: a :math:`2^{k-p}` full
    factorial of the base factors in :func:`pydoe.ff2n` order (last base
    factor fastest), the generated columns being the signed products.

    The paper's screening design (pps, ppd, CP, pbs, pbd, CB with
    ``"E=ABC F=BCD"``) is the :math:`2^{6-2}_{IV}` design with
    ``I = ABCE = BCDF = ADEF``.

    References
    ----------
    Box, G. E. P., Hunter, J. S. and Hunter, W. G. (2005). *Statistics for
    Experimenters*, 2nd edition, Wiley, ch. 6. ISBN 978-0-471-71813-0.

    Examples
    --------
    >>> from doe import Factor, fractional_factorial
    >>> space = [Factor(n, 0.1, 0.5) for n in ("a1", "a2", "a3", "a4", "a5", "a6")]
    >>> ds = fractional_factorial(space, "E=ABC F=BCD")
    >>> ds.attrs["defining_relation"], int(ds.attrs["resolution"])
    ('I = ABCE = BCDF = ADEF', 4)
    """
    where = "doe.fractional_factorial"
    fs = _space(space, where, min_factors=3)
    center_points = _check_int(center_points, "center_points", where, 0)
    k = len(fs)
    words, pydoe_gen = _parse_generators(generators, k, where)
    if not words:
        raise _param_error(
            "generators",
            where,
            "a string defining at least one factor as a product of base factors "
            "(for none, use doe.full_factorial)",
            generators,
        )
    relation = _defining_relation(words)
    resolution = min(len(w) for _, w in relation)
    if resolution < 3:
        short = next(_word_str(s, w) for s, w in relation if len(w) == resolution)
        raise _param_error(
            "generators",
            where,
            "generators of a design of resolution III or more (no main effect aliased "
            f"with another); these give the word I = {short}",
            generators,
        )
    coded = pydoe.fracfact(pydoe_gen)
    coded = np.vstack([coded, _center_rows(k, center_points)])
    attrs = {
        "generators": " ".join(
            f"{_POSITION_LETTERS[pos]}={_word_str(sign, w)}" for pos, (sign, w) in sorted(words.items())
        ),
        "generators_pydoe": pydoe_gen,
        "factor_letters": " ".join(f"{_POSITION_LETTERS[i]}={f.label}" for i, f in enumerate(fs)),
        "defining_relation": "I = " + " = ".join(_word_str(s, w) for s, w in relation),
        "resolution": int(resolution),
        "center_points": center_points,
    }
    return design_dataset(fs, coded, "fractional_factorial", attrs=attrs)


def plackett_burman(space: SpaceLike) -> xr.Dataset:
    """Plackett-Burman two-level screening design.

    Parameters
    ----------
    space : FactorSpace or list of Factor or Factor
        The ``k`` factors.

    Returns
    -------
    xarray.Dataset
        The next multiple of 4 above ``k`` runs (``4 * (k // 4 + 1)``: 4 runs
        for 1-3 factors, 8 for 4-7, 12 for 8-11...), every column balanced and
        orthogonal to the others; main effects only (resolution III, partial
        aliasing with two-factor interactions).

    Notes
    -----
    The matrix is :func:`pydoe.pbdesign` (first ``k`` columns of a Hadamard
    matrix, pyDOE's run order).

    References
    ----------
    Plackett, R. L. and Burman, J. P. (1946). The design of optimum
    multifactorial experiments. *Biometrika* 33(4), 305-325.
    doi:10.1093/biomet/33.4.305
    """
    where = "doe.plackett_burman"
    fs = _space(space, where)
    coded = pydoe.pbdesign(len(fs))
    return design_dataset(fs, coded, "plackett_burman")


# --------------------------------------------------------------------------- response surfaces


def central_composite(
    space: SpaceLike,
    kind: str = "circumscribed",
    *,
    alpha: str = "rotatable",
    center_points: int | tuple[int, int] = (4, 4),
) -> xr.Dataset:
    """Central composite design (Box-Wilson) for second-order response surfaces.

    Parameters
    ----------
    space : FactorSpace or list of Factor
        The ``k >= 2`` factors.
    kind : {"circumscribed", "inscribed", "face_centred"}, default "circumscribed"
        Where the axial points go, with ``low``/``high`` always coded -1/+1:

        - ``"circumscribed"`` (``"ccc"``): factorial points at the factor
          bounds, axial points at +-alpha *beyond* them (five levels). A factor
          whose ``limits`` the axial points cross is refused.
        - ``"inscribed"`` (``"cci"``): axial points *at* the bounds (coded +-1)
          and the factorial points inside, at +-1/alpha; every run stays in
          [``low``, ``high``].
        - ``"face_centred"`` (``"ccf"``, ``"face_centered"``): axial points on
          the faces of the cube, alpha = 1 (three levels).
    alpha : {"rotatable", "orthogonal"}, default "rotatable"
        How the ratio of axial to factorial distance is chosen:
        rotatable gives :math:`(2^k)^{1/4}`, orthogonal (orthogonal blocking)
        depends on the centre points too. Ignored for face-centred designs.
    center_points : int or (int, int), default (4, 4)
        Centre runs in the (factorial block, axial block), as in
        :func:`pydoe.ccdesign`. An int ``n`` means ``(n, 0)``: all ``n`` centre
        runs go with the factorial block.

    Returns
    -------
    xarray.Dataset
        ``2**k + 2*k + sum(center_points)`` runs. Global attrs: ``kind``,
        ``alpha`` (distance of the axial points from the centre in coded
        units: alpha for circumscribed, 1 for inscribed and face-centred),
        ``factorial_distance`` (coded distance of the factorial points: 1, or
        1/alpha for inscribed), ``alpha_ratio`` (their ratio),
        ``alpha_criterion`` (not for face-centred), ``center_points`` (total),
        ``center_points_factorial`` and ``center_points_axial``.

    Notes
    -----
    Run order is :func:`pydoe.ccdesign`'s: the :math:`2^k` factorial points
    (ff2n order), their centre points, the :math:`2k` axial points
    (-a, +a for factor 1, then factor 2...), then the axial block's centre
    points. pyDOE scales the *inscribed* design by dividing the circumscribed
    factorial points by alpha and putting the axial points at +-1.

    References
    ----------
    Box, G. E. P. and Wilson, K. B. (1951). On the experimental attainment of
    optimum conditions. *J. R. Stat. Soc. B* 13(1), 1-45.
    doi:10.1111/j.2517-6161.1951.tb00067.x
    """
    where = "doe.central_composite"
    fs = _space(space, where, min_factors=2)
    k = len(fs)
    if not isinstance(kind, str) or kind.lower() not in _CCD_KINDS:
        raise _param_error(
            "kind", where, "one of 'circumscribed', 'inscribed', 'face_centred'", kind
        )
    kind = _CCD_KINDS[kind.lower()]
    if not isinstance(alpha, str) or alpha.lower() not in _CCD_ALPHAS:
        raise _param_error("alpha", where, "one of 'rotatable', 'orthogonal'", alpha)
    alpha_criterion = _CCD_ALPHAS[alpha.lower()]
    if _is_int(center_points):
        centers = (_check_int(center_points, "center_points", where, 0), 0)
    elif (
        isinstance(center_points, (tuple, list))
        and len(center_points) == 2
        and all(_is_int(c) and c >= 0 for c in center_points)
    ):
        centers = (int(center_points[0]), int(center_points[1]))
    else:
        raise _param_error(
            "center_points", where, "an int >= 0 or a pair of ints >= 0", center_points
        )

    coded = pydoe.ccdesign(k, center=centers, alpha=alpha_criterion, face=_PYDOE_FACE[kind])
    n_fact = 2**k
    factorial_distance = float(np.abs(coded[:n_fact]).max())
    axial = coded[n_fact + centers[0] : n_fact + centers[0] + 2 * k]
    axial_distance = float(np.abs(axial).max())
    attrs: dict[str, object] = {
        "kind": kind,
        "alpha": axial_distance,
        "factorial_distance": factorial_distance,
        "alpha_ratio": axial_distance / factorial_distance,
        "center_points": sum(centers),
        "center_points_factorial": centers[0],
        "center_points_axial": centers[1],
    }
    if kind != "face_centred":
        attrs["alpha_criterion"] = alpha_criterion
    return design_dataset(fs, coded, "central_composite", attrs=attrs)


def box_behnken(space: SpaceLike, *, center_points: int | None = None) -> xr.Dataset:
    """Box-Behnken three-level design for second-order response surfaces.

    Parameters
    ----------
    space : FactorSpace or list of Factor
        The ``k >= 3`` factors.
    center_points : int, optional
        Number of centre runs. Default: pyDOE's (3 for 3-4 factors, 6 for 5-7,
        12 for 11-12, ``k`` otherwise).

    Returns
    -------
    xarray.Dataset
        Runs at coded -1, 0, +1 only: no run at a corner of the cube, so no
        factor combination is pushed to all its extremes at once. Global attr
        ``center_points``.

    Notes
    -----
    :func:`pydoe.bbdesign`: for 3-5 factors, a :math:`2^2` factorial on every
    pair of factors with the others at the centre (pairs in lexicographic
    order), then the centre runs; from 6 factors, Box and Behnken's published
    incomplete-block designs.

    References
    ----------
    Box, G. E. P. and Behnken, D. W. (1960). Some new three level designs for
    the study of quantitative variables. *Technometrics* 2(4), 455-475.
    doi:10.1080/00401706.1960.10489912
    """
    where = "doe.box_behnken"
    fs = _space(space, where)
    if len(fs) < 3:
        raise _param_error("space", where, "a space of at least 3 factors", fs.names)
    if center_points is not None:
        center_points = _check_int(center_points, "center_points", where, 0)
    coded = pydoe.bbdesign(len(fs), center=center_points)
    n_center = int(np.sum(np.all(coded == 0, axis=1)))
    return design_dataset(fs, coded, "box_behnken", attrs={"center_points": n_center})


# --------------------------------------------------------------------------- space filling


def latin_hypercube(
    space: SpaceLike,
    samples: int,
    *,
    seed: int | np.random.Generator | None = None,
    criterion: str | None = None,
    iterations: int | None = None,
) -> xr.Dataset:
    """Latin hypercube sample of the factor box [``low``, ``high``].

    Parameters
    ----------
    space : FactorSpace or list of Factor or Factor
        The factors.
    samples : int
        Number of runs (>= 1). Each factor's range is cut into ``samples``
        equal strata and every stratum holds exactly one run.
    seed : int or numpy.random.Generator, optional
        Seed of :func:`numpy.random.default_rng` (or a Generator, which is
        advanced). With ``None`` the design is not reproducible.
    criterion : {"center", "maximin", "centermaximin", "correlation"}, optional
        pyDOE's optimisation criterion (short forms "c", "m", "cm", "corr"
        accepted): points at stratum centres, best minimum distance, both, or
        least correlation among ``iterations`` candidates. Default: plain
        random points within the strata. The maximin criteria need
        ``samples >= 2``; "correlation" needs 2 factors and 3 samples.
    iterations : int, optional
        Candidates tried by the maximin and correlation criteria (pyDOE's
        default 5).

    Returns
    -------
    xarray.Dataset
        ``samples`` runs. Global attrs ``samples``, and ``seed`` (an int seed
        only), ``criterion``, ``iterations`` when given.

    Notes
    -----
    :func:`pydoe.lhs` returns values in [0, 1]; they are mapped to coded
    [-1, 1], i.e. natural [``low``, ``high``].

    References
    ----------
    McKay, M. D., Beckman, R. J. and Conover, W. J. (1979). A comparison of
    three methods for selecting values of input variables in the analysis of
    output from a computer code. *Technometrics* 21(2), 239-245.
    doi:10.1080/00401706.1979.10489755
    """
    where = "doe.latin_hypercube"
    fs = _space(space, where)
    samples = _check_int(samples, "samples", where, 1)
    if criterion is not None:
        if not isinstance(criterion, str) or criterion.lower() not in _LHS_CRITERIA:
            raise _param_error(
                "criterion",
                where,
                "None or one of 'center', 'maximin', 'centermaximin', 'correlation'",
                criterion,
            )
        criterion = _LHS_CRITERIA[criterion.lower()]
        # pyDOE fails on these (no pairwise distance, undefined correlation).
        if criterion in ("maximin", "centermaximin") and samples < 2:
            raise _param_error(
                "samples", where, f"an int >= 2 with criterion={criterion!r}", samples
            )
        if criterion == "correlation" and (samples < 3 or len(fs) < 2):
            raise _param_error(
                "criterion",
                where,
                "used with at least 2 factors and 3 samples when 'correlation'",
                criterion,
            )
    if iterations is not None:
        iterations = _check_int(iterations, "iterations", where, 1)
    if seed is None or isinstance(seed, np.random.Generator):
        rng = np.random.default_rng(seed)
    elif _is_int(seed) and seed >= 0:
        rng = np.random.default_rng(int(seed))
    else:
        raise _param_error(
            "seed", where, "None, an int >= 0 or a numpy.random.Generator", seed
        )
    unit = pydoe.lhs(
        len(fs), samples=samples, criterion=criterion, iterations=iterations, seed=rng
    )
    coded = 2.0 * unit - 1.0
    attrs: dict[str, object] = {
        "samples": samples,
        "seed": int(seed) if _is_int(seed) else None,
        "criterion": criterion,
        "iterations": iterations,
    }
    return design_dataset(fs, coded, "latin_hypercube", attrs=attrs)
