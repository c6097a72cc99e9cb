"""What a run leaves in its folder: the Pareto front, trials.csv, designs and the plot."""
