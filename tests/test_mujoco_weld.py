"""MuJoCo's compliant grasp, measured in open loop (generator.simulation.plant.mujoco_weld): the
soft weld the MuJoCo plant uses is not the profile's spring, and what it is instead."""

import dataclasses

import pytest

from generator.description.system import load_system
from generator.simulation.plant.mujoco_weld import weld_stiffness
from generator.simulation.plant.profile import PlantProfile


@pytest.mark.parametrize("name", ["dual_puma560_rod", "triple_puma560_plate"])
def test_the_compliant_weld_is_far_stiffer_than_the_profiles_spring(name):
    """The weld's static stiffness per hand (arms locked, a static wrench on the object) is at
    least 30 x the profile's k_t and k_r (docs/loop_model.md quotes 130 x and 37 x on the dual
    PUMA rod), and softening the profile's spring ten-fold softens the weld by less than that:
    its stiffness is set in acceleration space through the rows' effective masses, not by k."""
    system = load_system(name)
    grasp = PlantProfile.realistic().grasp
    k_t, k_r = weld_stiffness(system, grasp)
    assert k_t > 30 * grasp.k_t and k_r > 30 * grasp.k_r
    soft = dataclasses.replace(grasp, k_t=grasp.k_t * 0.1, k_r=grasp.k_r * 0.1)
    s_t, s_r = weld_stiffness(system, soft)
    assert 0.1 * k_t < s_t < k_t
    assert s_r < k_r
