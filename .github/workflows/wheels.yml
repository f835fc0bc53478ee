# Builds the abi3 wheels (one per platform serves every Python >= 3.9) and the source
# distribution with maturin, so that users without a Rust toolchain can `pip install` a wheel.
# The project's own test run is .ci/run (README's test command); this workflow only packages.
name: wheels

on:
  push:
    tags: ["v*"]
  workflow_dispatch:

permissions:
  contents: read

jobs:
  wheels:
    strategy:
      fail-fast: false
      matrix:
        include:
          - { os: ubuntu-latest, target: x86_64, manylinux: auto }
          - { os: ubuntu-latest, target: aarch64, manylinux: auto }
          - { os: macos-13, target: x86_64 }
          - { os: macos-14, target: aarch64 }
          - { os: windows-latest, target: x64 }
    runs-on: ${{ matrix.os }}
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: Build the wheel
        uses: PyO3/maturin-action@v1
        with:
          target: ${{ matrix.target }}
          manylinux: ${{ matrix.manylinux || '' }}
          args: --release --out dist
      - name: Smoke test (native targets)
        if: matrix.target == 'x86_64' && runner.os == 'Linux' || runner.os == 'Windows' || matrix.os == 'macos-14'
        shell: bash
        run: |
          python -m pip install dist/*.whl
          python -c "import dynavar, numpy as np; print(dynavar.oadev(np.random.default_rng(0).standard_normal(1000)).devs[0])"
      - uses: actions/upload-artifact@v4
        with:
          name: wheel-${{ matrix.os }}-${{ matrix.target }}
          path: dist

  sdist:
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - uses: PyO3/maturin-action@v1
        with:
          command: sdist
          args: --out dist
      - uses: actions/upload-artifact@v4
        with:
          name: sdist
          path: dist
