"""The Rerun viewer layout for a `logtools mcap` file, saved as a blueprint (.rbl) for `rerun FILE.mcap FILE.rbl`.

Runs in the Python that has rerun-sdk (a separate venv, never the project's: see docs/logs.md, "The MCAP in a
viewer"); `python -m ffm.logtools.viewer_shot` calls it. Only the viewer's configuration is here, no data:
- a 3D view of the `/tf` frames (foxglove.FrameTransforms, which Rerun's MCAP loader turns into Transform3D
  between named frames) in frame `world`, each frame drawn as axes with its name (a TransformAxes3D visualizer
  on /tf: the loader logs transforms only, it draws nothing by itself);
- the transform tree (TransformsView) and the table of `/scene/robot` as Rerun decoded it (a protobuf struct).

and, as LAYOUT `tables`, what the loader made of the other topics, as tables: FFM_STATE/json (its payload, raw
bytes), /scene/trail (a protobuf struct) and /tf (Transform3D rows).

  python rerun_blueprint.py APPLICATION_ID OUT.rbl [3d|tables]
The application id is the one Rerun gives the MCAP (its file name without the extension).
"""
import sys


def main(argv):
    if len(argv) not in (2, 3) or argv[0] in ("-h", "--help") or argv[2:] not in ([], ["3d"], ["tables"]):
        print(__doc__.strip())
        return 0 if argv[:1] in (["-h"], ["--help"]) else 2
    import rerun as rr
    import rerun.blueprint as rrb
    app_id, out = argv[:2]
    if argv[2:] == ["tables"]:
        def q(*columns):   # the message column(s) only, not the channel and schema description
            return rrb.archetypes.DataframeQuery(timeline="message_log_time", select=["message_log_time", *columns])
        rrb.Blueprint(
            rrb.Vertical(
                rrb.DataframeView(name="FFM_STATE/json as loaded (message encoding json)", query=q("/FFM_STATE/json:McapMessage:data"),
                                  origin="/FFM_STATE/json"),
                rrb.Horizontal(
                    rrb.DataframeView(name="/scene/trail as loaded (foxglove.SceneUpdate)", query=q("/scene/trail:foxglove.SceneUpdate:message"),
                                      origin="/scene/trail"),
                    rrb.DataframeView(name="/tf as loaded (foxglove.FrameTransforms)", query=q(*(f"/tf:Transform3D:{c}" for c in
                                                ("parent_frame", "child_frame", "translation", "quaternion"))),
                                      origin="/tf")),
                row_shares=[1, 1]),
            rrb.TimePanel(state="collapsed", timeline="message_log_time"),
            rrb.BlueprintPanel(state="collapsed"),
            rrb.SelectionPanel(state="collapsed"),
            collapse_panels=False).save(app_id, out)
        return 0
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
