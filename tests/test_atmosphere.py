"""ISA against the US Standard Atmosphere 1976 table (geometric altitude)."""
import pytest

from models.atmosphere import AtmosphereRangeError, isa

# (altitude m, T K, p Pa, rho kg/m^3, a m/s) from the published 1976 table.
TABLE = [
    (0.0, 288.150, 101325.0, 1.2250, 340.294),
    (1000.0, 281.651, 89876.0, 1.1117, 336.435),
    (3000.0, 268.659, 70121.0, 0.90925, 328.584),
    (5000.0, 255.676, 54048.0, 0.73643, 320.545),
    (10000.0, 223.252, 26500.0, 0.41351, 299.532),
    (11000.0, 216.774, 22700.0, 0.36480, 295.154),
    (15000.0, 216.650, 12111.0, 0.19476, 295.069),
    (20000.0, 216.650, 5529.3, 0.088910, 295.069),
]


@pytest.mark.parametrize("h, T, p, rho, a", TABLE)
def test_isa_matches_standard_table(h, T, p, rho, a):
    T_, p_, rho_, a_ = isa(h)
    assert T_ == pytest.approx(T, abs=2e-3)
    assert p_ == pytest.approx(p, rel=2e-4)
    assert rho_ == pytest.approx(rho, rel=2e-4)
    assert a_ == pytest.approx(a, abs=2e-3)


@pytest.mark.parametrize("h", [-1001.0, 20001.0, float("nan")])
def test_isa_rejects_altitude_outside_model(h):
    with pytest.raises(AtmosphereRangeError, match="altitude"):
        isa(h)


def test_isa_complex_step_gives_density_gradient():
    h, step = 2000.0, 1e-30
    drho_cs = isa(h + step * 1j)[2].imag / step
    drho_fd = (isa(h + 0.5)[2] - isa(h - 0.5)[2]) / 1.0
    assert drho_cs == pytest.approx(drho_fd, rel=1e-6)
