"""Aerodynamic databases from flight estimates: table fits (fit.py), prior fusion (fusion.py),
the database container (database.py), exports (export_jsbsim.py, export_tables.py) and the
proof of match in the 6-DOF simulator (validate.py). Pure: arrays and dataclasses in and out;
``analysis.jobs.aero`` reads and writes the catalog."""
