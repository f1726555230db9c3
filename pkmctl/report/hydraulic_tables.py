"""A hydraulic machine's report tables (the HSP campaign): its claims, the PaLiDA sections it leaves
out, the identified cylinders, the tracking per controller variant, the learning runs, provenance.
Lengths in um, frequencies in Hz."""
from __future__ import annotations

import numpy as np

from pkmctl.control.laws import label as law_label
from pkmctl.report import hydraulic_claims as hc
from pkmctl.report.hydraulic_sources import HydraulicCampaign
from pkmctl.report.tables import CLAIM_COLUMNS, Table, _claim_rows, provenance

UM = 1e6
VARIANTS = {"none": "no feedforward", "velocity": "velocity feedforward (the paper's)",
            "controller": "the preset's full feedforward (nominal numbers)",
            "actuator": "identified actuator model", "full": "identified actuator model + rigid bodies"}


def claims(c: HydraulicCampaign) -> Table:
    return Table("claims", "The HSP's claims", CLAIM_COLUMNS, _claim_rows(c, hc.CLAIMS),
                 "Generated from the artefacts: each claim is declared once (pkmctl/report/hydraulic_claims.py) with the "
                 "datasets it reads, its measure and its criterion; the paper's two claims about the HSP, then issue "
                 "24's drive-file targets. Tracking: RMS of the true strut-length error while the motion moves; "
                 "learning: the worst strut's e_RMS per trial against its noise floor.")


def beyond(c: HydraulicCampaign) -> Table:
    return Table("beyond", "Findings beyond the paper", CLAIM_COLUMNS, _claim_rows(c, hc.BEYOND),
                 "The same form: declared once, judged on the artefacts.")


def skipped(c: HydraulicCampaign) -> Table:
    return Table("skipped", "PaLiDA's claims and sections this report leaves out", ["left out", "why"],
                 [list(row) for row in hc.SKIPPED], "The PaLiDA report's claims that make no sense for the HSP.")


def actuators(c: HydraulicCampaign) -> Table:
    a = c.actuators
    columns = [("flow gain K [m^3/(s sqrt(Pa))]", a.flow_gain, a.flow_gain_std),
               ("bulk modulus beta_0 [Pa]", a.bulk_modulus, a.bulk_modulus_std),
               ("valve frequency [Hz]", a.valve_frequency_hz, a.valve_frequency_std),
               ("null leakage x_0 [1]", a.null_leakage, a.null_leakage_std),
               ("internal leakage C_i [m^3/(s Pa)]", a.internal_leakage, a.internal_leakage_std)]
    rows = [[i + 1] + [x for _, v, s in columns for x in (("not identifiable", "") if np.isnan(v[i])
                                                           else (float(v[i]), float(s[i])))] for i in range(6)]
    return Table("actuators", "Identified cylinders", ["cylinder"] + [f"{n}{s}" for n, _, _ in columns
                                                                       for s in ("", " std")], rows,
                 "identify-actuators: the chamber equations from the multisine run, the leakage from the blocked-piston "
                 "test (docs/hsp.md, Actuator identification).")


def tracking(c: HydraulicCampaign) -> Table:
    rows = []
    for t in c.tracking:
        for v in t.tracking.error_true:
            rms = hc.strut_rms(t, v)
            worst, ratio = hc.worst_over_others(rms)
            path = t.tracking.path_error[v][t.tracking.moving]
            rows.append([t.task, VARIANTS[v], UM * hc.overall_rms(t, v)] + [UM * float(x) for x in rms]
                        + [worst + 1, ratio, UM * float(np.sqrt(np.mean(path ** 2)))])
    return Table("tracking", "Tracking per controller variant",
                 ["task", "variant", "RMS over struts [um]"] + [f"strut {i} [um]" for i in range(1, 7)]
                 + ["worst strut", "worst / median of others [1]", "RMS path error [um]"], rows,
                 "evaluate-actuator-feedforward: every truth effect on, nominal noise, the monitors off; RMS of the "
                 "true strut-length error while the desired motion moves.")


def learning_results(c: HydraulicCampaign) -> Table:
    rows = []
    for r in c.learning:
        e, floor = hc.worst_strut(r)
        n = hc.first_within(r)
        bw = hc.bandwidth_hz(r, c.sample_time) if r.floor_error is not None else float("nan")
        rows.append([r.task, law_label(r.law), r.factor, UM * e[0], UM * e[-1], UM * floor, e[-1] / floor,
                     e[0] / e[-1], "never" if n is None else n, bw])
    return Table("learning_results", "Learning runs",
                 ["task", "law", "gate factor [1]", "trial 0 [um]", "last trial [um]", "noise floor [um]",
                  "last / floor [1]", "trial 0 / last [1]", "first trial within 2 x floor", "learning bandwidth [Hz]"],
                 rows, "Worst strut's e_RMS (true lengths); each run from the preset's full feedforward, every truth "
                 "effect and the noise on.")


BUILDERS = (claims, beyond, skipped, actuators, tracking, learning_results, provenance)


def all_tables(c: HydraulicCampaign) -> list[Table]:
    """Every table, in the report's order."""
    return [build(c) for build in BUILDERS]


# the report's sections (as html.SECTIONS: key, title, figure names, table names)
SECTIONS = (
    ("claims", "The HSP's claims and this campaign", [], ["claims", "beyond", "skipped"]),
    ("identification", "Actuator identification", [], ["actuators"]),
    ("tracking", "Tracking per controller variant", ["tracking_variants"], ["tracking"]),
    ("learning", "Learning: drive-file iteration and the paper's laws", ["learning_curves", "periodograms"],
     ["learning_results"]),
    ("provenance", "Provenance", [], ["provenance"]),
)
