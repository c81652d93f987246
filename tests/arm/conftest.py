"""Fixtures for the robolab.arm tests (robots loaded once per session)."""

from __future__ import annotations

import pytest

import robolab.arm as arm


@pytest.fixture(scope="session")
def panda() -> arm.Robot:
    """The example-robot-data Panda (fingers locked, 7 joints)."""
    return arm.load_robot("panda")


@pytest.fixture(scope="session")
def planar() -> arm.Robot:
    """robolab's planar 2R arm."""
    return arm.load_robot("planar_2r")


@pytest.fixture(scope="session")
def single() -> arm.Robot:
    """robolab's single link."""
    return arm.load_robot("single_link")


@pytest.fixture(scope="session")
def kinova() -> arm.Robot:
    """Kinova Jaco2: continuous joints, pinocchio q stores (cos, sin)."""
    return arm.load_robot("kinova")
