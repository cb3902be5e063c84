"""Tests of controllers.baselines."""
