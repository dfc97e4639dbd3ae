"""Simulator: rooms, the four VL53L5CX sensors, the Crazyflie's flight
response and people who chase (issue 3; docs/simulator.md)."""
from eval.sim.flight import FlightParams, FlightState
from eval.sim.runner import Trajectory, run_episode
from eval.sim.scenario import Scenario, ScenarioError, load, parse
from eval.sim.sensor import SensorParams, ToFDeck
from eval.sim.world import World

load_scenario = load

__all__ = ["FlightParams", "FlightState", "Scenario", "ScenarioError", "SensorParams",
           "ToFDeck", "Trajectory", "World", "load", "load_scenario", "parse", "run_episode"]
