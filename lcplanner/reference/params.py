"""The reference drivers' parameters, each with its source and unit.

Sources: UN Regulation No. 157 (ALKS), Annex 4 Appendix 3 of the original text ("Guidance on
traffic disturbance critical scenarios for ALKS"; Annex 3 of the 01 series of amendments), Table 1
and paragraphs 3.4.1 to 3.4.3 (the careful and competent human driver, performance model 1);
the 01 series, Annex 3 paragraph 3.4 and Table 3 (the Fuzzy Safety Model, performance model 2),
which is Mattas et al., "Fuzzy Surrogate Safety Metrics for real-time assessment of rear-end
collision risk", Accident Analysis & Prevention 148 (2020) 105794, section 3; the JRC's
reference implementation (ec-jrc/JRC-FSM, utility/vehicle.py) where the texts give no number.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

G = 9.81  # [m/s^2] the g of "0.774 g" as the JRC implementation takes it (the text gives none)


@dataclasses.dataclass(frozen=True, slots=True)
class CCHDMParams:
    """The careful and competent human driver (R157 Annex 4 Appendix 3, performance model 1).

    Perception, decision, reaction (Appendix 3, Figure 1): a hazard is perceived at its risk
    perception point, judged after ``risk_evaluation_time``, and braked for ``reaction_time``
    later, with the foot off the accelerator in between; the brake then builds at ``jerk`` up to
    ``max_deceleration``. The driver only brakes: it stays in its lane.
    """

    # [m] Table 1, 3.4.1: "Deviation of the centre of a vehicle over 0.375 m from the centre of
    # the driving lane" is the risk perception point of a lane change (cut-in and cut-out)
    wandering_zone: float = 0.375
    # which moment perceives a cut-in: "wandering_zone" (Table 1: the cutting-in vehicle's centre
    # leaves the wandering zone of its lane towards the ego's lane) or "overlap" (the JRC's
    # comparison runs, models.CC_check_safety_cut_in: its body overlaps the ego's laterally)
    cut_in_perception: Literal["wandering_zone", "overlap"] = "wandering_zone"
    # [s] Table 1 "Risk evaluation time 0.4 seconds": from the risk perception point to the
    # decision. 0 by default as in the JRC's implementation, which starts the 0.75 s at the
    # perception itself (docs/reference-drivers.md, "Where lcsim differs")
    risk_evaluation_time: float = 0.0
    # [s] Table 1 "Time duration from having finished perception until starting deceleration
    # 0.75 seconds" (Figure 1: accelerator release, then the foot moves to the brake)
    reaction_time: float = 0.75
    # [m/s^2] the deceleration while the foot is off the accelerator during the reaction time;
    # the regulation gives no figure: the JRC's vehicle.CC_release_deceleration
    lift_off_deceleration: float = 0.4
    # [m/s^3] Table 1 "Jerking time to full deceleration 0.6 seconds to 0.774 g": 0.774 g / 0.6 s
    jerk: float = 12.65
    # [m/s^2] Table 1: 0.774 g (road friction 1.0)
    max_deceleration: float = 0.774 * G
    # [s] 3.4.1: "2 sec is specified as the maximum Time To Collision (TTC) below which it was
    # concluded that there is a danger of collision in the longitudinal direction" (cut-in)
    critical_ttc: float = 2.0
    # [s] 3.4.2: "2 sec is specified as the maximum Time Head Way (THW)" (cut-out; also the
    # deceleration scenario's following distance, 3.4.3)
    critical_thw: float = 2.0
    # [m/s^2] 3.4.3: "The risk perception time begins when the leading vehicle exceeds a
    # deceleration threshold 5 m/s^2". (The JRC's car-following runs react to any braking of the
    # lead, models.CC_check_safety is never safe; milder braking is met here by the room rule.)
    lead_braking_threshold: float = 5.0
    # [m] lcsim's addition for a leader the regulation gives no rule for (slower, but no critical
    # cut-in, no cut-out; braking below the threshold): the driver brakes when braking after its
    # reaction time would leave no more than this much room (the FSM's d1, 01 series Table 3)
    stop_margin: float = 2.0


@dataclasses.dataclass(frozen=True, slots=True)
class FSMParams:
    """The Fuzzy Safety Model (R157 01 series Annex 3 paragraph 3.4, Table 3; Mattas et al. 2020).

    A lateral safety check (3.4.2.1) selects the vehicles that can reach the ego's path before the
    ego is past them; the longitudinal check computes the proactive and the critical fuzzy safety
    surfaces (PFS, CFS, 3.4.2.2); their risk starts the reaction time, after which the braking
    demand (3.4.2.3) is built at ``jerk``.
    """

    reaction_time: float = 0.75  # [s] Table 3 "Reaction time of the ALKS vehicle tau"
    comfortable_deceleration: float = 4.0  # [m/s^2] Table 3 b_ego,comf
    max_braking: float = 6.0  # [m/s^2] Table 3 b_ego,max: the CFS's full demand
    leader_braking: float = 7.0  # [m/s^2] Table 3 b_cut-in,max: the other vehicle's assumed braking
    stop_margin: float = 2.0  # [m] Table 3 d1: the distance left when both have stopped
    jerk: float = 12.65  # [m/s^3] Table 3 "Jerking (road friction 1.0)"
    # [m/s^2] the physical cap of any demand (0.774 g, as the JRC's FSM_max_deceleration)
    max_deceleration: float = 0.774 * G
    # [s] 3.4.2.1 (d): the margin of the lateral check's time comparison
    lateral_margin: float = 0.1
    # [m] 3.4.3 (c): a cut-out's revealed vehicle counts once the cutting-out vehicle's centre
    # is outside the wandering zone of the lane's centre
    wandering_zone: float = 0.375


CCHDM_PARAMS = CCHDMParams()
FSM_PARAMS = FSMParams()
