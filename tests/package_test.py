#!/usr/bin/python3
"""The installed package as an outside project meets it: `cmake --install` into a temporary
prefix, then a project of its own (tests/package/) does find_package(starref CONFIG), links
starref::core and starref::formats, includes <starref/core/rotation.h>, and runs. The installed
programs answer --version.

usage: package_test.py BUILD_DIR SOURCE_DIR SCRATCH_DIR
"""
import os
import shutil
import subprocess
import sys
import unittest

BUILD, SOURCE, SCRATCH = sys.argv[1:4]
del sys.argv[1:4]


def run(*args, **kw):
    r = subprocess.run(list(args), capture_output=True, text=True, **kw)
    if r.returncode != 0:
        raise AssertionError(f"{' '.join(args)} exited {r.returncode}\n{r.stdout[-4000:]}\n{r.stderr[-4000:]}")
    return r.stdout


class InstalledPackageTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        shutil.rmtree(SCRATCH, ignore_errors=True)
        os.makedirs(SCRATCH)
        cls.prefix = os.path.join(SCRATCH, "prefix")
        run("cmake", "--install", BUILD, "--prefix", cls.prefix)

    def test_programs_print_their_version(self):
        for program in ("starref", "starref-server"):
            out = run(os.path.join(self.prefix, "bin", program), "--version")
            self.assertEqual(out.strip(), "starref 0.1.0", program)

    def test_the_installed_programs_find_the_installed_pages(self):
        web = os.path.join(self.prefix, "share", "starref", "web")
        for page in ("index.html", "session.html", "starref.css", "common.js", "sessions.js", "session.js"):
            self.assertTrue(os.path.isfile(os.path.join(web, page)), page)
        # A report written by the installed program is built from the installed pages (not the
        # source tree's), found beside its bin/.
        moved = os.path.join(SCRATCH, "moved-prefix")
        shutil.copytree(self.prefix, moved, dirs_exist_ok=True)
        with open(os.path.join(moved, "share", "starref", "web", "session.html")) as f:
            page = f.read()
        with open(os.path.join(moved, "share", "starref", "web", "session.html"), "w") as f:
            f.write(page.replace("<title>", "<title>installed copy "))
        sim = os.path.join(SCRATCH, "sim")
        run(os.path.join(moved, "bin", "starref"), "simulate", "--out", sim, "--duration-s", "30")
        out = os.path.join(SCRATCH, "report.html")
        r = subprocess.run([os.path.join(moved, "bin", "starref"), "report", "--ihdst", os.path.join(sim, "ihdst.csv"),
                            "--ins", os.path.join(sim, "ins.csv"), "--out", out], capture_output=True, text=True)
        self.assertIn(r.returncode, (0, 3), r.stderr)  # 3: no Earth orientation given, so not OK
        with open(out) as f:
            self.assertIn("<title>installed copy ", f.read())

    def test_the_python_package_is_installed_with_its_stubs(self):
        site = os.path.join(self.prefix, "lib", "python3", "dist-packages")
        out = run("/usr/bin/python3", "-c", "import starref, starref.v1.starref_pb2 as pb; "
                  "print(starref.__file__); print(pb.AssessmentSummary.DESCRIPTOR.full_name)",
                  env=dict(os.environ, PYTHONPATH=site))
        path, name = out.split()
        self.assertTrue(path.startswith(site), path)
        self.assertEqual(name, "starref.v1.AssessmentSummary")

    def test_headers_keep_their_folders(self):
        include = os.path.join(self.prefix, "include", "starref")
        for header in ("core/rotation.h", "core/version.h", "formats/csv_reader.h", "client/starref_client.h",
                       "proto/translation.h", "v1/starref.pb.h"):
            self.assertTrue(os.path.isfile(os.path.join(include, header)), header)
        # The command line is a program, not a library: its headers are not installed.
        self.assertFalse(os.path.exists(os.path.join(include, "client", "cli")))

    def test_an_outside_project_builds_and_runs(self):
        build = os.path.join(SCRATCH, "consumer")
        run("cmake", "-S", os.path.join(SOURCE, "tests", "package"), "-B", build,
            f"-DCMAKE_PREFIX_PATH={self.prefix}", "-DCMAKE_BUILD_TYPE=Release")
        run("cmake", "--build", build, "-j2")
        lines = dict(line.split(" ", 1) for line in run(os.path.join(build, "consumer")).splitlines())
        # 30° about z, against the identity.
        self.assertAlmostEqual(float(lines["angle_deg"]), 30.0, delta=1e-9)
        self.assertEqual(lines["version"], "0.1.0")
        self.assertEqual(lines["has_qw"], "1")

    def test_a_newer_version_request_is_refused(self):
        project = os.path.join(SCRATCH, "wants-9")
        os.makedirs(project, exist_ok=True)
        with open(os.path.join(project, "CMakeLists.txt"), "w") as f:
            f.write("cmake_minimum_required(VERSION 3.25)\nproject(p LANGUAGES CXX)\n"
                    "find_package(starref 9.0 CONFIG REQUIRED)\n")
        r = subprocess.run(["cmake", "-S", project, "-B", os.path.join(project, "build"),
                            f"-DCMAKE_PREFIX_PATH={self.prefix}"], capture_output=True, text=True)
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("0.1.0", r.stdout + r.stderr)


if __name__ == "__main__":
    unittest.main(verbosity=2)
