"""The Rerun viewer layout for a `logtools mcap` file, saved as a blueprint (.rbl) for `rerun FILE.mcap FILE.rbl`.

Runs in the Python that has rerun-sdk (a separate venv, never the project's: see docs/logs.md, "The MCAP in a
viewer"); `python -m ffm.logtools.viewer_shot` calls it. Only the viewer's configuration is here, no data:
- a 3D view of the `/tf` frames (foxglove.FrameTransforms, which Rerun's MCAP loader turns into Transform3D
  between named frames) in frame `world`, each frame drawn as axes with its name (a TransformAxes3D visualizer
  on /tf: the loader logs transforms only, it draws nothing by itself);
- the transform tree (TransformsView) and the table of `/scene/robot` as Rerun decoded it (a protobuf struct).

  python rerun_blueprint.py APPLICATION_ID OUT.rbl
The application id is the one Rerun gives the MCAP (its file name without the extension).
"""
import sys


def main(argv):
    if len(argv) != 2 or argv[0] in ("-h", "--help"):
        print(__doc__.strip())
        return 0 if argv[:1] in (["-h"], ["--help"]) else 2
    import rerun as rr
    import rerun.blueprint as rrb
    app_id, out = argv
    view3d = rrb.Spatial3DView(
        name="3D: the /tf frames in world", origin="/", contents=["/tf"],
        spatial_information=rrb.SpatialInformation(target_frame="world", show_axes=False),
        # the paper's scenario lies in the x-z plane (y ~ 0): look along +y, z up
        eye_controls=rrb.EyeControls3D(kind=rrb.Eye3DKind.Orbital, position=(0.7, -3.3, 1.5),
                                       look_target=(0.7, 0.0, 1.3), eye_up=(0.0, 0.0, 1.0)),
        overrides={"/tf": rr.TransformAxes3D(0.2, show_frame=True).visualizer()})
    bp = rrb.Blueprint(
        rrb.Horizontal(
            view3d,
            rrb.Vertical(rrb.TransformsView(name="transform tree (/tf)"),
                         rrb.DataframeView(name="/scene/robot as decoded (foxglove.SceneUpdate)",
                                           origin="/scene/robot"),
                         row_shares=[3, 2]),
            column_shares=[3, 2]),
        rrb.TimePanel(state="expanded", timeline="message_log_time"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        collapse_panels=False)
    bp.save(app_id, out)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
