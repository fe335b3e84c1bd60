"""JSBSim export: the database as an ``<aerodynamics>`` element (functions with tables), and a
complete minimal aircraft around it (metrics, mass balance, one turbine engine, a direct
flight control) for loading, trimming and linearising in JSBSim.

Conventions of the XML: JSBSim's English units at the force level (``aero/qbar-psf`` times
``metrics/Sw-sqft`` [ft^2] gives lbf, times ``metrics/bw-ft`` or ``metrics/cbarw-ft`` lbf ft);
coefficients nondimensional per rad as stored. Table axes: alpha ``aero/alpha-rad`` (rows),
Mach ``velocities/mach`` (columns), altitude ``position/h-sl-meters``, dynamic pressure
``aero/qbar-psf`` (breakpoints converted from Pa). Forces are in body axes (``X``, ``Y``,
``Z``) from CX = CL sin a - CD cos a, CZ = -CL cos a - CD sin a with CD = CD0 + k CL^2, the
resolution ftdb's simulator uses; moments ``ROLL``, ``PITCH``, ``YAW`` about the aerodynamic
reference point (placed at the CG). Rates: ``velocities/{p,q,r}-aero-rad_sec`` times
``aero/bi2vel`` (b/2V) or ``aero/ci2vel`` (cbar/2V); alpha-dot ``aero/alphadot-rad_sec``.
Controls: ``fcs/elevator-pos-rad`` (trailing edge down positive, as ftdb), ``fcs/rudder-pos-rad``
(trailing edge left positive, as ftdb) and ``fcs/left-aileron-pos-rad`` (JSBSim: positive rolls
right, i.e. minus ftdb's right-trailing-edge-down aileron), so the aileron terms change sign.
"""

from __future__ import annotations

from collections.abc import Mapping
from xml.sax.saxutils import escape

from analysis.aero.database import AeroTables, Coefficient
from analysis.design.models import Airframe

M2FT = 1.0 / 0.3048
KG2LB = 1.0 / 0.45359237
KGM2_SLUGFT2 = 1.0 / 1.3558179483314004
N2LBF = 1.0 / 4.4482216152605
PA2PSF = 1.0 / 47.88025898

PROPERTY = {"alpha": "aero/alpha-rad", "mach": "velocities/mach",
            "altitude": "position/h-sl-meters", "qbar": "aero/qbar-psf"}  # fmt: skip
AXIS_SCALE = {"alpha": 1.0, "mach": 1.0, "altitude": 1.0, "qbar": PA2PSF}
#: Control properties and the sign of each ftdb control in JSBSim's convention.
CONTROLS = {"de": ("fcs/elevator-pos-rad", 1.0), "da": ("fcs/left-aileron-pos-rad", -1.0),
            "dr": ("fcs/rudder-pos-rad", 1.0)}  # fmt: skip
#: Terms per equation: coefficient -> multiplying property (None: constant term).
TERMS = {
    "CL": {"CL0": None, "CLa": "aero/alpha-rad", "CLq": "q", "CLadot": "adot", "CLde": "de"},
    "Cm": {"Cm0": None, "Cma": "aero/alpha-rad", "Cmq": "q", "Cmadot": "adot", "Cmde": "de"},
    "CY": {"CY0": None, "CYb": "aero/beta-rad", "CYp": "p", "CYr": "r", "CYda": "da",
           "CYdr": "dr"},
    "Cl": {"Cl0": None, "Clb": "aero/beta-rad", "Clp": "p", "Clr": "r", "Clda": "da",
           "Cldr": "dr"},
    "Cn": {"Cn0": None, "Cnb": "aero/beta-rad", "Cnp": "p", "Cnr": "r", "Cnda": "da",
           "Cndr": "dr"},
}  # fmt: skip
_RATE = {"p": ("velocities/p-aero-rad_sec", "aero/bi2vel"),
         "r": ("velocities/r-aero-rad_sec", "aero/bi2vel"),
         "q": ("velocities/q-aero-rad_sec", "aero/ci2vel"),
         "adot": ("aero/alphadot-rad_sec", "aero/ci2vel")}  # fmt: skip


def _num(v: float) -> str:
    return f"{v:.8g}"


def _table(c: Coefficient, indent: str) -> str:
    g = c.grid
    if len(g.axes) > 2:
        raise ValueError(f"{c.name}: JSBSim export takes tables of 1 or 2 axes, not {len(g.axes)}")
    bps = [[b * AXIS_SCALE[a] for b in bp] for a, bp in zip(g.axes, g.breakpoints, strict=True)]
    lines = [f"{indent}<table>"]
    lookups = ("row", "column")
    for k, a in enumerate(g.axes):
        lines.append(f'{indent}  <independentVar lookup="{lookups[k]}">{PROPERTY[a]}'
                     "</independentVar>")  # fmt: skip
    lines.append(f"{indent}  <tableData>")
    if len(g.axes) == 1:
        for x, v in zip(bps[0], c.value, strict=True):
            lines.append(f"{indent}    {_num(x)} {_num(v)}")
    else:
        lines.append(f"{indent}    {'':>14} " + " ".join(f"{_num(x):>14}" for x in bps[1]))
        for i, x in enumerate(bps[0]):
            row = " ".join(f"{_num(v):>14}" for v in c.value[i])
            lines.append(f"{indent}    {_num(x):>14} {row}")
    lines.append(f"{indent}  </tableData>")
    lines.append(f"{indent}</table>")
    return "\n".join(lines)


def _factor(prop: str | None, name: str) -> str:
    if prop is None:
        return ""
    if prop in _RATE:
        rate, scale = _RATE[prop]
        return f"<property>{rate}</property> <property>{scale}</property>"
    if prop in CONTROLS:
        cprop, sign = CONTROLS[prop]
        out = f"<property>{cprop}</property>"
        return out + (" <value>-1</value>" if sign < 0 else "")
    return f"<property>{prop}</property>"


def aerodynamics_xml(tables: AeroTables, *, title: str = "") -> str:
    """The ``<aerodynamics>`` element of a database (module docstring for conventions)."""
    out = ["<aerodynamics>"]
    if title:
        out.append(f"  <!-- {escape(title)} -->")
    for name, c in tables.coefficients.items():
        out.append(f'  <function name="aero/coefficient/{name}">')
        out.append(f"    <description>{name} (ftdb aero database)</description>")
        out.append(_table(c, "    "))
        out.append("  </function>")
    for eq, terms in TERMS.items():
        out.append(f'  <function name="aero/function/{eq}">')
        out.append("    <sum>")
        for coef, prop in terms.items():
            f = _factor(prop, coef)
            ref = f"<property>aero/coefficient/{coef}</property>"
            out.append(f"      <product>{ref} {f}</product>" if f else f"      {ref}")
        out.append("    </sum>")
        out.append("  </function>")
    out.append('  <function name="aero/function/CD">')
    out.append("    <sum><property>aero/coefficient/CD0</property>")
    out.append("      <product><property>aero/coefficient/k</property>"
               "<property>aero/function/CL</property><property>aero/function/CL</property>"
               "</product></sum>")  # fmt: skip
    out.append("  </function>")
    cl, cd, a = ("<property>aero/function/CL</property>", "<property>aero/function/CD</property>",
                 "<property>aero/alpha-rad</property>")  # fmt: skip
    qs = "<property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property>"
    axes = {
        "X": f"<difference><product>{cl}<sin>{a}</sin></product>"
             f"<product>{cd}<cos>{a}</cos></product></difference>",
        "Y": "<property>aero/function/CY</property>",
        "Z": f"<product><value>-1</value><sum><product>{cl}<cos>{a}</cos></product>"
             f"<product>{cd}<sin>{a}</sin></product></sum></product>",
        "ROLL": "<property>aero/function/Cl</property> <property>metrics/bw-ft</property>",
        "PITCH": "<property>aero/function/Cm</property> <property>metrics/cbarw-ft</property>",
        "YAW": "<property>aero/function/Cn</property> <property>metrics/bw-ft</property>",
    }  # fmt: skip
    for axis, body in axes.items():
        out.append(f'  <axis name="{axis}">')
        out.append(f'    <function name="aero/force-moment/{axis}">')
        out.append(f"      <product>{qs} {body}</product>")
        out.append("    </function>")
        out.append("  </axis>")
    out.append("</aerodynamics>")
    return "\n".join(out) + "\n"


def engine_xml(name: str, thrust_max: float) -> str:
    """A plain turbine (no afterburner): thrust = throttle share of ``thrust_max`` [N] at every
    Mach and altitude (flat idle and military tables)."""
    lbf = thrust_max * N2LBF
    flat = (
        '<table><independentVar lookup="row">velocities/mach</independentVar>'
        '<independentVar lookup="column">atmosphere/density-altitude</independentVar>'
        "<tableData>\n -10000 60000\n 0.0 {v} {v}\n 2.0 {v} {v}\n</tableData></table>"
    )
    return (
        f'<?xml version="1.0"?>\n<turbine_engine name="{escape(name)}">\n'
        f"  <milthrust>{_num(lbf)}</milthrust>\n  <bypassratio>0.0</bypassratio>\n"
        "  <tsfc>0.0</tsfc>\n  <bleed>0.0</bleed>\n  <idlen1>30.0</idlen1>\n"
        "  <idlen2>60.0</idlen2>\n  <maxn1>100.0</maxn1>\n  <maxn2>100.0</maxn2>\n"
        "  <augmented>0</augmented>\n  <injected>0</injected>\n"
        f'  <function name="IdleThrust">{flat.format(v="0.0")}</function>\n'
        f'  <function name="MilThrust">{flat.format(v="1.0")}</function>\n'
        "</turbine_engine>\n"
    )


def _contacts() -> str:
    """Three ground contacts 4 ft below the CG (JSBSim needs some; they never touch in flight)."""
    out = ["  <ground_reactions>"]
    for name, x, y, brake in (("NOSE", -3, 0, "NONE"), ("LEFT_MAIN", 1, -3, "LEFT"),
                              ("RIGHT_MAIN", 1, 3, "RIGHT")):  # fmt: skip
        out.append(
            f'    <contact type="BOGEY" name="{name}">\n'
            f'      <location unit="FT"><x>{x}</x><y>{y}</y><z>-4</z></location>\n'
            "      <static_friction>0.8</static_friction>"
            "<dynamic_friction>0.5</dynamic_friction>"
            '<rolling_friction>0.02</rolling_friction><spring_coeff unit="LBS/FT">5000'
            '</spring_coeff><damping_coeff unit="LBS/FT/SEC">1000</damping_coeff>'
            f'<max_steer unit="DEG">0</max_steer><brake_group>{brake}</brake_group>'
            "<retractable>0</retractable>\n    </contact>"
        )
    out.append("  </ground_reactions>\n")
    return "\n".join(out)


def _flight_control() -> str:
    """Pilot plus trim command of each surface, clipped to +-1 and scaled to radians."""
    out = ['  <flight_control name="direct">', '    <channel name="surfaces">']
    for surface, trim, limit, pos in (
        ("elevator", "pitch", 0.35, "elevator"),
        ("aileron", "roll", 0.30, "left-aileron"),
        ("rudder", "yaw", 0.35, "rudder"),
    ):
        out.append(
            f'      <summer name="{surface}-sum"><input>fcs/{surface}-cmd-norm</input>'
            f"<input>fcs/{trim}-trim-cmd-norm</input><clipto><min>-1</min><max>1</max>"
            f'</clipto></summer>\n      <aerosurface_scale name="{surface}">'
            f"<input>fcs/{surface}-sum</input><range><min>-{limit}</min><max>{limit}</max>"
            f"</range><output>fcs/{pos}-pos-rad</output></aerosurface_scale>"
        )
    out += ["    </channel>", "  </flight_control>\n"]
    return "\n".join(out)


def aircraft_xml(name: str, mg: Airframe, aerodynamics: str, engine: str) -> str:
    """A complete JSBSim aircraft file: the CG, aerodynamic reference point and engine at the
    origin, thrust along body x, the flight controls passing the normalised commands to the
    surfaces (+-0.35 rad elevator and rudder, +-0.30 rad aileron). ``mg.ixz`` is the product
    of inertia (integral of x z dm), as in ftdb's equations of motion."""
    ft = lambda v: _num(v * M2FT)  # noqa: E731
    return f"""<?xml version="1.0"?>
<fdm_config name="{escape(name)}" version="2.0" release="BETA">
  <fileheader><author>ftdb</author><description>aero database export</description></fileheader>
  <metrics>
    <wingarea unit="FT2">{_num(mg.s * M2FT**2)}</wingarea>
    <wingspan unit="FT">{ft(mg.b)}</wingspan>
    <chord unit="FT">{ft(mg.cbar)}</chord>
    <location name="AERORP" unit="IN"><x>0</x><y>0</y><z>0</z></location>
    <location name="EYEPOINT" unit="IN"><x>0</x><y>0</y><z>0</z></location>
    <location name="VRP" unit="IN"><x>0</x><y>0</y><z>0</z></location>
  </metrics>
  <mass_balance negated_crossproduct_inertia="true">
    <!-- JSBSim's ixz here is minus the product of inertia (integral of x z dm) -->
    <ixx unit="SLUG*FT2">{_num(mg.ix * KGM2_SLUGFT2)}</ixx>
    <iyy unit="SLUG*FT2">{_num(mg.iy * KGM2_SLUGFT2)}</iyy>
    <izz unit="SLUG*FT2">{_num(mg.iz * KGM2_SLUGFT2)}</izz>
    <ixz unit="SLUG*FT2">{_num(-mg.ixz * KGM2_SLUGFT2)}</ixz>
    <emptywt unit="LBS">{_num(mg.mass * KG2LB)}</emptywt>
    <location name="CG" unit="IN"><x>0</x><y>0</y><z>0</z></location>
  </mass_balance>
{_contacts()}  <propulsion>
    <engine file="{escape(engine)}">
      <location unit="IN"><x>0</x><y>0</y><z>0</z></location>
      <orient unit="DEG"><roll>0</roll><pitch>0</pitch><yaw>0</yaw></orient>
      <feed>0</feed>
      <thruster file="direct">
        <location unit="IN"><x>0</x><y>0</y><z>0</z></location>
        <orient unit="DEG"><roll>0</roll><pitch>0</pitch><yaw>0</yaw></orient>
      </thruster>
    </engine>
    <tank type="FUEL">
      <location unit="IN"><x>0</x><y>0</y><z>0</z></location>
      <capacity unit="LBS">1000</capacity><contents unit="LBS">1</contents>
    </tank>
  </propulsion>
{_flight_control()}{aerodynamics}</fdm_config>
"""


def write_aircraft(root, name: str, tables: AeroTables, airframe: Airframe,
                   thrust_max: float) -> str:  # fmt: skip
    """Write ``root/aircraft/<name>/<name>.xml``, its engine (``thrust_max`` [N]) and the
    direct thruster under ``root/engine``; returns the aircraft name to load (JSBSim root
    ``root``)."""
    from pathlib import Path

    root = Path(root)
    (root / "aircraft" / name).mkdir(parents=True, exist_ok=True)
    (root / "engine").mkdir(parents=True, exist_ok=True)
    (root / "engine" / f"{name}_engine.xml").write_text(engine_xml(f"{name}_engine", thrust_max))
    (root / "engine" / "direct.xml").write_text('<?xml version="1.0"?>\n<direct name="Direct"/>\n')
    aero = aerodynamics_xml(tables, title=name)
    text = aircraft_xml(name, airframe, aero, f"{name}_engine")
    (root / "aircraft" / name / f"{name}.xml").write_text(text)
    return name


def airframe_of(geometry: Mapping[str, float], config: Mapping[str, float]) -> Airframe:
    """The Airframe of an aircraft definition's geometry (s, b, cbar) and configuration."""
    return Airframe(
        s=float(geometry["s"]), b=float(geometry["b"]), cbar=float(geometry["cbar"]),
        mass=float(config["mass"]), ix=float(config["ix"]), iy=float(config["iy"]),
        iz=float(config["iz"]), ixz=float(config.get("ixz") or 0.0),
    )  # fmt: skip
