"""Fixture hardware: catalogue elements on a baseplate grid, their solids and checks, the shop's outputs.

A :class:`~fixturekit.hardware.catalog.Catalog` (a TOML file) describes a baseplate and its
elements; :func:`~fixturekit.hardware.realise.realise_contacts` turns a layout's contacts, given in
plate coordinates (mm; a hole at the origin, z = 0 on the plate's top face, +z up), into one
element in one grid hole each; :mod:`~fixturekit.hardware.bodies` builds the element solids and
checks them against the part (access) and the part's loading path; :mod:`~fixturekit.hardware.shop`
writes what the shop builds from (fixture table, bill of materials, setup sheet), and
:mod:`~fixturekit.hardware.assembly` describes the plate and elements for CAD (the FreeCAD workbench).
"""
