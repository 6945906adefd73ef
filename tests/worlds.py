"""Worlds written by hand for the tests that work their numbers out by hand."""

# one robot r1 on a 1 x 5 line, starting at 1; one request s at 4
LINE = """
format: tltlc.world
version: 1
name: line
graph:
  grid: {rows: 1, cols: 5}
requests:
  s: {at: [4]}
agents:
  r1: {start: 1, services: [s]}
horizon: 10
actions: neighbors
constants: {go: 0.5, do: 1.0}
"""
