<AGMModel>
	<symbol id="1" type="ta" x="100" y="0" />
</AGMModel>
