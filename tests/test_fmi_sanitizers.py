"""The shim under AddressSanitizer and UndefinedBehaviorSanitizer: no report.

Every exported FMU is rebuilt from its own sources with ``-fsanitize=address,undefined``
(tendonvib.fmus.build.recompile_fmu). Then, each in a subprocess:

* the conformance tests (tests/test_fmi_conformance.py: every function in every state, NULL
  arguments, bad values, FMU states, logging) and their short fmpy simulations run on those
  builds, with the ASan runtime preloaded into Python and Python's allocator switched to
  malloc, so that every buffer the tests hand to the FMU has red zones;
* a small C driver (below) goes through the same kinds of calls with leak detection on, which
  Python itself would drown (it does not free everything at exit).
"""

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description

from tendonvib.fmus import VALVE_MODELS, build_fmu
from tendonvib.fmus.build import _fmi_header_dir, recompile_fmu

# -O0 (after the build's -O2, so it wins): every load, store and arithmetic operation of the source
# stays in the binary with its check (an optimiser may remove some), and gcc builds the eight FMUs
# in a third of the time it takes at -O2 (measured: 11 s against 38 s of CPU, Valve.Actuator's
# generated code 4 s against 16 s); the calls the tests make cost the same either way.
SANITIZE = ("-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer", "-g", "-O0")
TESTS = Path(__file__).resolve().parent
REPORTS = ("ERROR: AddressSanitizer", "ERROR: LeakSanitizer", "runtime error:")

DRIVER = r"""
#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment e, fmi2String n, fmi2Status s, fmi2String c, fmi2String m, ...) {
    (void)e; (void)n; (void)s; (void)c; (void)m;
}
#define F(name) name##TYPE* name = (name##TYPE*)dlsym(lib, #name)
#define OK(call) if ((call) != fmi2OK) { fprintf(stderr, "driver line %d: call failed\n", __LINE__); return 5; }
#define FAILS(call) if ((call) != fmi2Error) { fprintf(stderr, "driver line %d: no error\n", __LINE__); return 6; }

int main(int argc, char** argv) {
    void* lib = dlopen(argv[1], RTLD_NOW);
    const char* guid = argv[2];
    size_t nx = (size_t)atoi(argv[3]);
    fmi2ValueReference u = (fmi2ValueReference)atoi(argv[4]), y = (fmi2ValueReference)atoi(argv[5]);
    fmi2ValueReference dx0 = (fmi2ValueReference)atoi(argv[6]);
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    double *x = malloc(nx * sizeof(double)), *dx = malloc(nx * sizeof(double)), v = 1e-3, out, nan_ = NAN;
    fmi2Byte* blob;
    size_t size = 0, i;
    int kind, k, enter, term;
    F(fmi2Instantiate); F(fmi2FreeInstance); F(fmi2SetupExperiment); F(fmi2EnterInitializationMode);
    F(fmi2ExitInitializationMode); F(fmi2Terminate); F(fmi2Reset); F(fmi2SetReal); F(fmi2GetReal);
    F(fmi2DoStep); F(fmi2GetFMUstate); F(fmi2SetFMUstate); F(fmi2FreeFMUstate); F(fmi2SerializedFMUstateSize);
    F(fmi2SerializeFMUstate); F(fmi2DeSerializeFMUstate); F(fmi2GetDirectionalDerivative);
    F(fmi2EnterContinuousTimeMode); F(fmi2SetContinuousStates); F(fmi2GetDerivatives); F(fmi2SetTime);
    F(fmi2SetDebugLogging); F(fmi2GetNominalsOfContinuousStates); F(fmi2CompletedIntegratorStep);
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 2; }
    for (i = 0; i < nx; i++) x[i] = 1e-4 * (double)i;
    /* refused instantiations allocate nothing */
    if (fmi2Instantiate("x", fmi2CoSimulation, "{not-the-guid}", "", &cb, 0, 1)) return 3;
    if (fmi2Instantiate(NULL, fmi2CoSimulation, guid, "", &cb, 0, 1)) return 3;
    for (kind = 0; kind < 2; kind++) {
        fmi2Component c = fmi2Instantiate("leaks", (fmi2Type)kind, guid, "", &cb, 0, 1);
        fmi2FMUstate s = NULL, t = NULL;
        if (!c) return 4;
        OK(fmi2SetDebugLogging(c, fmi2True, 0, NULL));
        FAILS(fmi2DoStep(c, 0.0, 1e-3, 1));     /* wrong state */
        OK(fmi2Reset(c));
        if (kind == fmi2ModelExchange) OK(fmi2GetNominalsOfContinuousStates(c, dx, nx));
        OK(fmi2SetupExperiment(c, 1, 1e-6, 0.0, 1, 1.0));
        OK(fmi2EnterInitializationMode(c));
        OK(fmi2SetReal(c, &u, 1, &v));
        OK(fmi2ExitInitializationMode(c));
        if (kind == fmi2ModelExchange) {
            OK(fmi2EnterContinuousTimeMode(c));
            for (k = 0; k < 100; k++) {
                OK(fmi2SetTime(c, 1e-4 * k));
                OK(fmi2SetContinuousStates(c, x, nx));
                OK(fmi2GetDerivatives(c, dx, nx));
                OK(fmi2GetDirectionalDerivative(c, &dx0, 1, &u, 1, &v, &out));
                OK(fmi2CompletedIntegratorStep(c, 1, &enter, &term));
            }
        } else {
            for (k = 0; k < 100; k++) {
                OK(fmi2SetReal(c, &u, 1, &v));
                OK(fmi2DoStep(c, 5e-5 * k, 5e-5, 1));
                OK(fmi2GetReal(c, &y, 1, &out));
                OK(fmi2GetDirectionalDerivative(c, &y, 1, &u, 1, &v, &out));
            }
        }
        if (kind == fmi2CoSimulation) FAILS(fmi2DoStep(c, 5e-3, 1.0, 1)); /* past the stop time */
        OK(fmi2GetFMUstate(c, &s));
        OK(fmi2GetFMUstate(c, &s));             /* reuses s */
        OK(fmi2SerializedFMUstateSize(c, s, &size));
        blob = malloc(size);
        OK(fmi2SerializeFMUstate(c, s, blob, size));
        FAILS(fmi2SetReal(c, &u, 1, &nan_));    /* into the error state */
        OK(fmi2DeSerializeFMUstate(c, blob, size, &t));
        FAILS(fmi2DeSerializeFMUstate(c, blob, size - 1, &t));
        blob[size - 9] ^= 1;                    /* a damaged state: the checksum refuses it */
        FAILS(fmi2DeSerializeFMUstate(c, blob, size, &t));
        blob[size - 9] ^= 1;
        OK(fmi2SetFMUstate(c, t));
        OK(fmi2FreeFMUstate(c, &s));
        OK(fmi2FreeFMUstate(c, &t));
        free(blob);
        OK(fmi2Terminate(c));
        fmi2FreeInstance(c);
        fmi2FreeInstance(c);                    /* twice: ignored */
    }
    free(x);
    free(dx);
    return 0;
}
"""


def _asan_runtime() -> str:
    path = subprocess.run(["gcc", "-print-file-name=libasan.so"], capture_output=True, text=True).stdout.strip()
    if not os.path.isabs(path):
        pytest.skip("gcc has no AddressSanitizer runtime here")
    return path


def _check(proc: subprocess.CompletedProcess, what: str) -> None:
    output = proc.stdout + proc.stderr
    assert proc.returncode == 0, f"{what} failed (exit {proc.returncode}):\n{output[-6000:]}"
    for report in REPORTS:
        assert report not in output, f"{what}: sanitizer report\n{output[-6000:]}"


@pytest.mark.slow
def test_shim_under_address_and_undefined_behaviour_sanitizers(fmus, tmp_path):
    runtime = _asan_runtime()
    folder = tmp_path / "asan"
    folder.mkdir()
    sources = fmus | {name: build_fmu(name) for name in VALVE_MODELS}  # every FMU the conformance tests take
    built = {name: recompile_fmu(path, folder / path.name, SANITIZE) for name, path in sources.items()}
    env = dict(
        os.environ,
        LD_PRELOAD=runtime,
        PYTHONMALLOC="malloc",
        ASAN_OPTIONS="detect_leaks=0:abort_on_error=0",
        UBSAN_OPTIONS="print_stacktrace=1",
        TENDONVIB_TEST_FMU_DIR=str(folder),
        TMPDIR=str(tmp_path),
    )
    # -s: a sanitizer ends the process at once; pytest's captured output would be lost
    command = [sys.executable, "-m", "pytest", "-q", "-s", "-p", "no:cacheprovider"]
    command += [f"--basetemp={tmp_path / 'pytest'}", str(TESTS / "test_fmi_conformance.py")]
    proc = subprocess.run(
        command,
        env=env,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
    )
    _check(proc, "the conformance tests on the sanitized FMUs")

    source = tmp_path / "driver.c"
    source.write_text(DRIVER)
    driver = tmp_path / "driver"
    cc = subprocess.run(
        ["gcc", *SANITIZE, f"-I{_fmi_header_dir()}", str(source), "-o", str(driver), "-ldl", "-lm"],
        capture_output=True,
        text=True,
    )
    assert cc.returncode == 0, cc.stderr
    for name, fmu in built.items():
        unzip = tmp_path / "unzipped" / name
        with zipfile.ZipFile(fmu) as archive:
            archive.extractall(unzip)
        md = read_model_description(str(fmu))
        u = next(v for v in md.modelVariables if v.causality == "input").valueReference
        y = next(v for v in md.modelVariables if v.causality == "output").valueReference
        so = unzip / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
        args = [str(driver), str(so), md.guid, str(md.numberOfContinuousStates), str(u), str(y)]
        args.append(str(md.derivatives[0].variable.valueReference))
        env = dict(os.environ, ASAN_OPTIONS="detect_leaks=1", UBSAN_OPTIONS="print_stacktrace=1")
        _check(subprocess.run(args, env=env, capture_output=True, text=True, timeout=120), f"the C driver on {name}")
