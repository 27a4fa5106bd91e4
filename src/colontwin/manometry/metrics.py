"""Clinical metrics of an HRM map: contraction events, amplitude, duration, propagation velocity, patch effect.

Plain numpy/scipy on arrays: ``t`` (s, (n_t,)), ``z`` (cm, (n_z,), proximal z = 0), ``p`` (kPa, (n_t, n_z)), either
reading of a run (the catheter, ``hrm.csv``; the Lame estimate, ``hrm_lame.csv``); :func:`load_reading` reads one
from a run folder. The one API of the metrics; the code is in :mod:`~colontwin.manometry.events` (detection and
the events' measures), :mod:`~colontwin.manometry.patch_effect` and :mod:`~colontwin.manometry.readings`.
Definitions (docs/model/manometry.md, *HRM metrics*):

* **Polarity.** A contraction raises the catheter's pressure (``polarity=+1``, clinical HRM). The Lame estimate of a
  contracting ring is a hoop-stress *fall* (negative p_i at p0 = 0, docs/model/manometry.md), so it is analysed with
  ``polarity=-1``: every metric below works on the excursion ``polarity * p``, amplitudes are its magnitude (kPa).
* **Baseline** of a sensor: the ``baseline_percentile`` (default 10th) of its excursion over the record, i.e. the
  level the trace sits at between contractions (robust when no quiescent period exists); or a number (kPa) given.
* **Events**: the connected regions (8-neighbour, scipy.ndimage.label) of the (t, z) map where the excursion above
  baseline reaches the isobaric contour ``level`` (kPa; default ``level_fraction`` = 25 % of the map's largest
  rise), as an isobaric contour outlines a pressure event in clinical HRM (Chen et al. 2018 outline high-amplitude
  waves with a 20 mmHg isobar; the model's pressures are far below clinical ones, hence a relative level).
* **Amplitude** (kPa): per sensor the event's peak above the baseline (three-point parabolic refinement of the
  sampled maximum); the event's amplitude is the mean over its sensors (``amplitude_max`` the largest).
* **Duration** (s): per sensor the time the trace stays above half its amplitude (full width at half maximum,
  crossings interpolated linearly; NaN when the record ends first); the event's duration is the mean over sensors.
  ``durations_isobar``: time above the isobaric level.
* **Velocity** (cm/s): least-squares fit t_k = t_c + (z_k - z_c) / v of the onset times (isobar crossings,
  interpolated linearly between samples; ``timing="peak"``: the refined peak times) of the event's sensors.
  v > 0 is antegrade (proximal to distal, oral to anal), v < 0 retrograde; ``extent_cm`` = z_max - z_min of the
  sensors covered.
* **Kind** (Corsetti et al. 2019, Nat Rev Gastroenterol Hepatol 16:559, consensus terminology; Dinning et al. 2014,
  Neurogastroenterol Motil 26:1443, colonic HRM motor patterns):
  ``"isolated"`` fewer than ``min_sensors`` (3) sensors: a non-propagating, segmental pressure event;
  ``"simultaneous"`` |v| >= ``v_simultaneous`` (50 cm/s) or all onsets equal: a simultaneous pressure wave /
  (when it spans the whole catheter) a pan-colonic pressurisation, a rise recorded at once at every sensor;
  ``"propagating"`` onsets monotone in z (within half a sample) at a finite |v|: a propagating sequence
  (propagating contraction / motor pattern; clinically 0.5-10 cm/s, high-amplitude ones around 1 cm/s);
  ``"non-propagating"`` anything else (onsets out of order).
  ``v_simultaneous`` and ``min_sensors`` are ours: clinical criteria use >= 3 adjacent sensors on 1-cm catheters;
  our sensors are 1.39 cm apart. The sampling limits what can be told from simultaneous: onsets one sample
  ``dt`` apart across the extent give |v| = extent / dt (e.g. 48.6 cm / 0.4 s = 120 cm/s), interpolation of the
  crossings resolves somewhat faster waves.
* **Patch effect** (:func:`patch_effect`): against a healthy map on the same mesh, per sensor the envelope
  A_k = max over t of the excursion above baseline; the patch sensors are those within the patch's axial semi-axis
  r_max of its centre; ``peak_ratio`` = max A over the patch sensors / the same for the healthy map; the gap is the
  change d_k = A_ref,k - A_k at the sensor of largest |d_k| within 2 r_max of the centre (``depth_kPa`` > 0: a gap,
  < 0: a local excess; ``depth_ratio`` = A / A_ref there) and its full width at half depth (cm, edges interpolated
  linearly between sensors).
"""

from __future__ import annotations

from colontwin.manometry.events import (
    KINDS,
    Event,
    detect_events,
    envelope,
    event_lines,
    json_number,
    sensor_baseline,
    summarize,
)
from colontwin.manometry.patch_effect import PatchEffect, patch_effect, patch_sensors
from colontwin.manometry.readings import READINGS, Reading, ReadingError, load_reading

__all__ = ["KINDS", "READINGS", "Event", "PatchEffect", "Reading", "ReadingError", "detect_events", "envelope",
           "event_lines", "json_number", "load_reading", "patch_effect", "patch_sensors", "sensor_baseline",
           "summarize"]
