"""Run inside FreeCAD's GUI under xvfb-run: the Fixture workbench, its task panel, a screenshot.

Reads FK_TEST_OUT; writes FK_TEST_OUT/results.json, FK_TEST_OUT/view.png (View.saveImage) and
FK_TEST_OUT/screen.png (the screen grab), then quits FreeCAD. QWidget.grab() would give a blank
3-D view, so neither image uses it.
"""

import json
import os
import traceback

import FreeCAD as App
import FreeCADGui as Gui
import Part
from PySide2 import QtCore, QtWidgets

OUT = os.environ["FK_TEST_OUT"]
results = {}


def make_part():
    """An L-shaped bracket with a bore and a slot, through STEP like a part from another CAD tool."""
    base = Part.makeBox(80, 50, 12)
    wall = Part.makeBox(14, 50, 50, App.Vector(0, 0, 12))
    shape = base.fuse(wall).removeSplitter()
    shape = shape.cut(Part.makeCylinder(8, 12, App.Vector(50, 25, 0)))
    shape = shape.cut(Part.makeCylinder(6, 14, App.Vector(0, 25, 40), App.Vector(1, 0, 0)))
    path = os.path.join(OUT, "bracket.step")
    shape.exportStep(path)
    return Part.read(path)


def report_view_text():
    for widget in Gui.getMainWindow().findChildren(QtWidgets.QTextEdit):
        if widget.objectName() == "Report view" or "Report" in widget.objectName():
            return widget.toPlainText()
    return None


def main():
    try:
        results["workbenches"] = sorted(Gui.listWorkbenches())
        Gui.activateWorkbench("FixtureWorkbench")
        results["active"] = Gui.activeWorkbench().name()
        results["commands"] = sorted(c for c in Gui.listCommands() if c.startswith("Fixturekit_"))
        import fixturekit_freecad as fk
        import fixturekit_freecad_gui as fg

        doc = App.newDocument("Bracket")
        part = doc.addObject("Part::Feature", "Bracket")
        part.Shape = make_part()
        doc.recompute()
        Gui.Selection.clearSelection()
        Gui.Selection.addSelection(part)
        results["run_study_active"] = Gui.Command.get("Fixturekit_RunStudy").isActive() if hasattr(
            Gui, "Command") else None

        # Run study opens its task panel on the selected solid
        Gui.runCommand("Fixturekit_RunStudy")
        QtWidgets.QApplication.processEvents()
        dialog = Gui.Control.activeDialog()
        results["task_panel"] = bool(dialog)
        if dialog:
            Gui.Control.closeDialog()
        Gui.Selection.clearSelection()
        Gui.Selection.addSelection(part)

        # a failing study: its one-line error in the report view, no dialog, the panel stays
        panel = fg.StudyPanel(part)
        panel.folder.setText(os.path.join(OUT, "bad"))
        panel.options = lambda: {"mu": 5.0}
        results["bad_group"] = panel.run() is not None
        QtWidgets.QApplication.processEvents()
        results["report_view"] = report_view_text()
        results["dialogs"] = [w.windowTitle() for w in QtWidgets.QApplication.topLevelWidgets()
                              if isinstance(w, QtWidgets.QMessageBox) and w.isVisible()]
        Gui.Selection.removeObserver(panel)

        # the study through the task panel, with a face picked in the 3-D view kept free
        panel = fg.StudyPanel(part)
        top = next(i for i, f in enumerate(part.Shape.Faces)
                   if f.normalAt(0, 0).z > 0.99 and abs(f.CenterOfMass.z - 12) < 1e-6)
        Gui.Selection.addSelection(doc.Name, part.Name, fk.face_name(top))
        results["picked"] = [panel.keep_free.item(i).text() for i in range(panel.keep_free.count())]
        panel.folder.setText(os.path.join(OUT, "study"))
        panel.scheme.setCurrentIndex(panel.scheme.findText("free"))   # a 5-fixel search with its progress
        panel.contacts.setValue(5)
        # a smaller search than the default (what the panel does with its progress and result is the
        # same): the panel's options and headless.py's --set options
        panel_options = panel.options
        panel.options = lambda: {**panel_options(), "set": ["search.max_layouts=1500", "search.refine_top=2",
                                                             "fixture.analysis_top=10"]}
        # the study runs in a QProcess: the event loop keeps turning (a timer ticks) meanwhile
        ticks = []
        timer = QtCore.QTimer()
        timer.timeout.connect(lambda: ticks.append(1))
        timer.start(50)
        seen = []
        Gui.getMainWindow().statusBar().messageChanged.connect(lambda text: seen.append(text))
        group = panel.run()
        timer.stop()
        results["ticks_during_study"] = len(ticks)
        results["status_messages"] = list(seen)
        results["run_messages"] = list(panel.study.messages)
        results["study_state"] = panel.study.state
        Gui.Selection.removeObserver(panel)
        results["group"] = None if group is None else {
            "label": group.Label, "p": group.p, "rank": group.Rank, "ranked": group.Ranked,
            "fixels": [{"role": f.Role, "face": f.Face, "colour": list(f.ViewObject.ShapeColor)}
                       for f in fk.fixels_of(group)]}
        Gui.Selection.clearSelection()
        if group is not None:  # the tree shows the fixels (the screenshot is the README's)
            Gui.ActiveDocument.scrollToTreeItem(fk.fixels_of(group)[-1].ViewObject)
        view = Gui.ActiveDocument.ActiveView
        view.viewIsometric()
        view.fitAll()
        Gui.updateGui()
        view.saveImage(os.path.join(OUT, "view.png"), 900, 600, "White")
        for _ in range(5):
            QtWidgets.QApplication.processEvents()
        QtWidgets.QApplication.primaryScreen().grabWindow(0).save(os.path.join(OUT, "screen.png"))

        # a second study, cancelled from the status bar's button while it runs
        panel2 = fg.StudyPanel(part)
        panel2.folder.setText(os.path.join(OUT, "cancelled"))
        panel2.contacts.setValue(6)
        run = panel2.start()
        results["cancel_button_in_status_bar"] = run.cancel_button.isVisible()
        loop = QtCore.QEventLoop()
        QtCore.QTimer.singleShot(1500, loop.quit)
        loop.exec_()
        results["running_before_cancel"] = run.state == "running"
        run.cancel_button.click()
        results["cancel"] = {"state": run.state, "group": run.group is not None,
                             "process_running": run.process.state() != QtCore.QProcess.NotRunning,
                             "button_visible": run.cancel_button.isVisible(),
                             "fixture_groups": len([o for o in doc.Objects if "StudyFolder" in o.PropertiesList])}
        Gui.Selection.removeObserver(panel2)

        # Open report: the report in a web view of its own
        windows = len(Gui.getMainWindow().findChildren(QtWidgets.QMdiSubWindow))
        Gui.runCommand("Fixturekit_OpenReport")
        for _ in range(20):
            QtWidgets.QApplication.processEvents()
        results["report_windows"] = len(Gui.getMainWindow().findChildren(QtWidgets.QMdiSubWindow)) - windows
        results["report_view_end"] = report_view_text()
    except Exception:
        results["error"] = traceback.format_exc()
    with open(os.path.join(OUT, "results.json"), "w") as f:
        json.dump(results, f, indent=1, default=str)
    os._exit(0)  # FreeCAD would ask to save the document


QtCore.QTimer.singleShot(1000, main)
