"""The real parts of the op-amp circuit, with the datasheet figures the models use
(docs/hardware.md section 3 gives the reasons for each choice).

Every number is the manufacturer's datasheet value at 25 C on +-15 V supplies ("typ" where the
datasheet gives no limit); the Monte Carlo draws each part's own value within the stated spread.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class OpAmp:
    """A precision op-amp: four per package."""

    part: str
    maker: str
    gbw: float  # Hz, unity-gain bandwidth (typ)
    slew: float  # V/s (typ)
    offset_max: float  # V, input offset voltage (max)
    gain_min: float  # DC open-loop gain (min)
    gain_typ: float
    swing: float  # V: the output reaches within this of each supply (10 kOhm load)
    supply_current: float  # A per amplifier (max)
    per_package: int = 4


@dataclass(frozen=True)
class Multiplier:
    """An analog multiplier W = (X1 - X2)(Y1 - Y2) / scale + Z."""

    part: str
    maker: str
    scale: float  # V
    gain_error_max: float  # relative, of full scale (the datasheet's total error)
    offset_max: float  # V, output offset (max)
    offset_trimmed: float  # V, output offset left after the build's trim (typ): what the Monte Carlo draws within
    bandwidth: float  # Hz, small-signal -3 dB
    output_swing: float  # V
    supply_current: float  # A (max)


@dataclass(frozen=True)
class Part:
    """Any other part: the BOM's line."""

    part: str
    maker: str
    description: str


# Quad, rail-to-rail in and out, 36 V: 10 MHz, 20 V/us, 25 uV max offset (OPA4192ID, TI SBOS620).
OPA4192 = OpAmp(
    part="OPA4192IDR",
    maker="Texas Instruments",
    gbw=10e6,
    slew=20e6,
    offset_max=25e-6,
    gain_min=10 ** (120 / 20),
    gain_typ=10 ** (140 / 20),
    swing=0.2,
    supply_current=1.2e-3,
)
# X Y / 10 V, 2 % max total error (1 % typ), 1 MHz, +-11 V output (AD633JRZ, Analog Devices).
AD633 = Multiplier(
    part="AD633JRZ",
    maker="Analog Devices",
    scale=10.0,
    gain_error_max=0.02,
    offset_max=50e-3,
    offset_trimmed=5e-3,
    bandwidth=1e6,
    output_swing=11.0,
    supply_current=6e-3,
)
# Low leakage (3 pA typ, 5 nA max at 75 V, 25 C), so an inactive clamp node stays at 0 even when the
# node signals are millivolts; its 0.8 us recovery is far below the circuit's RC (BAS116, Nexperia).
DIODE = Part("BAS116,215", "Nexperia", "low-leakage diode, 75 V, 3 pA typ, SOT-23 (the y clamps)")
# 16-bit, 4 channels, +-10 V outputs (AD5764BSUZ); two give the 6 load channels and a q.
DAC = Part("AD5764BSUZ", "Analog Devices", "quad 16-bit bipolar +-10 V DAC, SPI")
DAC_CHANNELS = 4
# 16-bit, 8 channels, +-10.24 V inputs, internal reference (ADS8688IDBT) for the forces.
ADC = Part("ADS8688IDBT", "Texas Instruments", "8-channel 16-bit bipolar +-10.24 V SAR ADC, SPI")
ADC_CHANNELS = 8
REFERENCE = Part("ADR445BRZ", "Analog Devices", "5.000 V reference, 0.04 %, 3 ppm/C (the DACs' REFIN)")
DECOUPLING = Part("GRM188R71H104KA93D", "Murata", "100 nF 50 V X7R 0603, per supply pin")
BULK = Part("GRM31CR61E106KA12L", "Murata", "10 uF 25 V X5R 1206, per rail at the board entry")
# TRACO TMR family, 24 V in, +-15 V out, isolated: (part, current per rail in A), smallest first.
SUPPLIES = (("TMR 3-2423", 0.100), ("TMR 6-2423", 0.200), ("TMR 10-2423", 0.333))
SUPPLY_MAKER = "TRACO"
# The clamp diode's reverse current below breakdown: the datasheet's typical 3 pA, its SPICE model's
# saturation current (the limit is 5 nA, and it doubles about every 10 C). N and Rs keep the model's
# forward voltage within the datasheet's maxima (0.9 V at 1 mA to 1.25 V at 150 mA); tt gives its
# 0.8 us recovery, Cjo its 2 pF.
DIODE_REVERSE_CURRENT = 3e-12
# Across each clamp diode: it closes the clamp op-amp's loop at high frequency while its diode
# is nearly off (a constraint with g and y both near 0), where the diode's own 2 pF let the
# op-amp relax between its rails (docs/hardware.md section 3).
CLAMP_CAPACITOR = Part("GRM1885C1H100JA01D", "Murata", "10 pF 50 V C0G 0603, across each clamp diode")
CLAMP_CAPACITANCE = 10e-12
DIODE_MODEL = f"DBAS116 D(Is={DIODE_REVERSE_CURRENT:g} Rs=0.5 N=1.75 Cjo=2p M=0.33 Vj=0.75 tt=1.1u Bv=85 Ibv=100u)"
SUPPLY_VOLTS = 15.0


def capacitor_part(farads: float) -> Part:
    """The integrators' C0G capacitor (5 %, stable, no dielectric absorption to speak of)."""
    size = "0805" if farads <= 10e-9 else "1206"
    return Part(f"C0G {size} {farads * 1e9:.3g} nF 5 % 50 V", "Murata GRM / KEMET C0G", "integrator capacitor")


def resistor_part(ohms: float, tolerance: float) -> str:
    """The Yageo RC0603 thick-film part number for ``ohms`` (RC0603FR-0745K3L = 45.3 kOhm, 1 %):
    F for 1 %, J for 5 %; the value code puts the multiplier letter where the decimal point is."""
    letter, unit = ("M", 1e6) if ohms >= 1e6 else ("K", 1e3) if ohms >= 1e3 else ("R", 1.0)
    digits = f"{ohms / unit:.3g}"
    code = digits.replace(".", letter) if "." in digits else digits + letter
    grade = "F" if tolerance <= 0.01 + 1e-12 else "J"
    return f"RC0603{grade}R-07{code}L"


def packages(amplifiers: int, per_package: int) -> int:
    return math.ceil(amplifiers / per_package)


def supply_for(current: float) -> tuple[str, int]:
    """The smallest converter of SUPPLIES that gives ``current`` (A per rail), or as many of the
    largest as it takes (their outputs in parallel through ORing diodes, or one per board section)."""
    for part, rated in SUPPLIES:
        if current <= rated:
            return part, 1
    part, rated = SUPPLIES[-1]
    return part, math.ceil(current / rated)
