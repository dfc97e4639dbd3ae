"""Simulator: rooms, the four VL53L5CX sensors, the Crazyflie's flight
response and people who chase (issue 3; docs/simulator.md)."""
from catchme.eval.sim.behaviours import BEHAVIOURS, register_behaviour
from catchme.eval.sim.flight import FlightParams, FlightState
from catchme.eval.sim.people import Person, PersonParams
from catchme.eval.sim.replay import Replay
from catchme.eval.sim.lead import LeadChaser
from catchme.eval.sim.runner import Trajectory, run_episode
from catchme.eval.sim.scenario import Scenario, ScenarioError, behaviour_sources, load, parse
from catchme.eval.sim.sensor import SensorParams, ToFDeck
from catchme.eval.sim.world import World

load_scenario = load

__all__ = ["BEHAVIOURS", "FlightParams", "FlightState", "LeadChaser", "Person", "PersonParams", "Replay", "Scenario",
           "ScenarioError", "SensorParams", "ToFDeck", "Trajectory", "World", "behaviour_sources",
           "load", "load_scenario", "parse", "register_behaviour", "run_episode"]
